/**
 * Joint positions → the physics reference (root pos, root quat, hinge angles).
 *
 * Per joint, parents first: the world rotation that best aligns the joint's
 * rest child-bone directions (skeleton offsets) with the target ones. Two or
 * more children (pelvis, spine3) fix it fully (Horn's quaternion method). One
 * child fixes it up to a twist about the bone: the twist is the one that lets
 * the child, within its limits, also point at the grandchild (a 1-D search),
 * starting from the joint's standing default. Leaves keep their default. The
 * local rotation is read out as Rx·Ry·Rz Euler angles (the hinge order, see
 * src/core/fk.ts) and clipped to the limits in skeleton.json; children are
 * then solved against the clipped, i.e. reachable, parent. With `twoBoneLimbs` the legs and arms are then solved
 * again as the procedural data makes them (TwoBoneLimbs).
 */

import { eulerXyzToMatrix } from '../core/fk';
import type { Skeleton } from '../core/skeleton';

type M = Float64Array;
const m3 = () => new Float64Array(9);

function mul(A: M, B: M, out: M): M {
  for (let i = 0; i < 3; i++)
    for (let j = 0; j < 3; j++) out[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
  return out;
}

/** out = Aᵀ · B */
function tmul(A: M, B: M, out: M): M {
  for (let i = 0; i < 3; i++)
    for (let j = 0; j < 3; j++) out[3 * i + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
  return out;
}

function apply(A: M, v: ArrayLike<number>, out: number[]): number[] {
  out[0] = A[0] * v[0] + A[1] * v[1] + A[2] * v[2];
  out[1] = A[3] * v[0] + A[4] * v[1] + A[5] * v[2];
  out[2] = A[6] * v[0] + A[7] * v[1] + A[8] * v[2];
  return out;
}

const unit = (v: number[]): number[] => {
  const n = Math.hypot(v[0], v[1], v[2]);
  return n > 1e-12 ? [v[0] / n, v[1] / n, v[2] / n] : [0, 0, 0];
};

/** Rotation by angle about unit axis (Rodrigues). */
function axisAngle(ax: number[], angle: number, out: M): M {
  const c = Math.cos(angle), s = Math.sin(angle), t = 1 - c, [x, y, z] = ax;
  out[0] = c + t * x * x; out[1] = t * x * y - s * z; out[2] = t * x * z + s * y;
  out[3] = t * x * y + s * z; out[4] = c + t * y * y; out[5] = t * y * z - s * x;
  out[6] = t * x * z - s * y; out[7] = t * y * z + s * x; out[8] = c + t * z * z;
  return out;
}

/** The smallest rotation taking unit a to unit b. */
function minimalRotation(a: number[], b: number[], out: M): M {
  const cx = a[1] * b[2] - a[2] * b[1], cy = a[2] * b[0] - a[0] * b[2], cz = a[0] * b[1] - a[1] * b[0];
  const s = Math.hypot(cx, cy, cz), c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  if (s < 1e-9) {
    if (c > 0) return axisAngle([1, 0, 0], 0, out);
    // opposite: half turn about any axis perpendicular to a
    const p = Math.abs(a[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    return axisAngle(unit([a[1] * p[2] - a[2] * p[1], a[2] * p[0] - a[0] * p[2], a[0] * p[1] - a[1] * p[0]]), Math.PI, out);
  }
  return axisAngle([cx / s, cy / s, cz / s], Math.atan2(s, c), out);
}

/** Rotation R maximising Σ bᵢ·(R aᵢ) (Horn 1987: top eigenvector of a 4×4 symmetric matrix, Jacobi). */
function hornRotation(a: number[][], b: number[][], out: M): M {
  const S = new Float64Array(9);
  for (let k = 0; k < a.length; k++) for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) S[3 * i + j] += a[k][i] * b[k][j];
  const [xx, xy, xz, yx, yy, yz, zx, zy, zz] = S;
  const N = [
    [xx + yy + zz, yz - zy, zx - xz, xy - yx],
    [yz - zy, xx - yy - zz, xy + yx, zx + xz],
    [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
    [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
  ];
  const V = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
  for (let sweep = 0; sweep < 30; sweep++) {
    let off = 0;
    for (let p = 0; p < 4; p++) for (let q = p + 1; q < 4; q++) off += N[p][q] ** 2;
    if (off < 1e-22) break;
    for (let p = 0; p < 4; p++)
      for (let q = p + 1; q < 4; q++) {
        if (Math.abs(N[p][q]) < 1e-30) continue;
        const th = (N[q][q] - N[p][p]) / (2 * N[p][q]);
        const t = Math.sign(th || 1) / (Math.abs(th) + Math.sqrt(th * th + 1));
        const c = 1 / Math.sqrt(t * t + 1), s = t * c;
        for (let k = 0; k < 4; k++) {
          const nkp = N[k][p], nkq = N[k][q];
          N[k][p] = c * nkp - s * nkq;
          N[k][q] = s * nkp + c * nkq;
        }
        for (let k = 0; k < 4; k++) {
          const npk = N[p][k], nqk = N[q][k];
          N[p][k] = c * npk - s * nqk;
          N[q][k] = s * npk + c * nqk;
        }
        for (let k = 0; k < 4; k++) {
          const vkp = V[k][p], vkq = V[k][q];
          V[k][p] = c * vkp - s * vkq;
          V[k][q] = s * vkp + c * vkq;
        }
      }
  }
  let best = 0;
  for (let i = 1; i < 4; i++) if (N[i][i] > N[best][best]) best = i;
  const [w, x, y, z] = [V[0][best], V[1][best], V[2][best], V[3][best]];
  quatToMat(w, x, y, z, out);
  return out;
}

function quatToMat(w: number, x: number, y: number, z: number, out: M): void {
  const n = Math.hypot(w, x, y, z);
  w /= n; x /= n; y /= n; z /= n;
  out[0] = 1 - 2 * (y * y + z * z); out[1] = 2 * (x * y - w * z); out[2] = 2 * (x * z + w * y);
  out[3] = 2 * (x * y + w * z); out[4] = 1 - 2 * (x * x + z * z); out[5] = 2 * (y * z - w * x);
  out[6] = 2 * (x * z - w * y); out[7] = 2 * (y * z + w * x); out[8] = 1 - 2 * (x * x + y * y);
}

/** Rotation matrix → unit quaternion (w, x, y, z) into out[o..o+4), w ≥ 0. */
export function matToQuat(R: M, out: Float64Array, o: number): void {
  const tr = R[0] + R[4] + R[8];
  let w, x, y, z;
  if (tr > 0) {
    const s = 2 * Math.sqrt(tr + 1);
    w = s / 4; x = (R[7] - R[5]) / s; y = (R[2] - R[6]) / s; z = (R[3] - R[1]) / s;
  } else if (R[0] > R[4] && R[0] > R[8]) {
    const s = 2 * Math.sqrt(1 + R[0] - R[4] - R[8]);
    w = (R[7] - R[5]) / s; x = s / 4; y = (R[1] + R[3]) / s; z = (R[2] + R[6]) / s;
  } else if (R[4] > R[8]) {
    const s = 2 * Math.sqrt(1 + R[4] - R[0] - R[8]);
    w = (R[2] - R[6]) / s; x = (R[1] + R[3]) / s; y = s / 4; z = (R[5] + R[7]) / s;
  } else {
    const s = 2 * Math.sqrt(1 + R[8] - R[0] - R[4]);
    w = (R[3] - R[1]) / s; x = (R[2] + R[6]) / s; y = (R[5] + R[7]) / s; z = s / 4;
  }
  const sg = w < 0 ? -1 : 1, n = Math.hypot(w, x, y, z) * sg;
  out[o] = w / n; out[o + 1] = x / n; out[o + 2] = y / n; out[o + 3] = z / n;
}

/** R = Rx(a)·Ry(b)·Rz(c) → (a, b, c) into out[o..o+3). */
function matToEuler(R: M, out: Float64Array, o: number): void {
  out[o + 1] = Math.asin(Math.max(-1, Math.min(1, R[2])));
  out[o] = Math.atan2(-R[5], R[8]);
  out[o + 2] = Math.atan2(-R[1], R[0]);
}

/**
 * The root's world rotation as PoseIk.solve fits it (its children's rest bones onto theirs in `pos`, Horn): with
 * it, where the solved reference will put the hips, whatever the plan's own bone lengths.
 */
export function rootRotation(skel: Skeleton, pos: ArrayLike<number>, po: number, out: M): M {
  const kids: number[] = [];
  for (let j = 1; j < skel.nJoints; j++) if (skel.parents[j] === 0) kids.push(j);
  const rest = kids.map((c) => unit([skel.offsets[3 * c], skel.offsets[3 * c + 1], skel.offsets[3 * c + 2]]));
  const to = kids.map((c) => unit([pos[po + 3 * c] - pos[po], pos[po + 3 * c + 1] - pos[po + 1], pos[po + 3 * c + 2] - pos[po + 2]]));
  return hornRotation(rest, to, out);
}

export interface IkOptions {
  /** clip hinge angles to skeleton.json's limits (default true; the actor's playback may turn it off) */
  clip?: boolean;
  /**
   * Legs and arms as the procedural data makes them (TwoBoneLimbs) rather than bone by bone: for the reactor's
   * reference, since the tracking policy learnt from that data's angles (default false).
   */
  twoBoneLimbs?: boolean;
}

/** rad: a foot pitched down less than this off its toes is taken as flat (the planner's noise) */
const MIN_TOE_OFF = 0.05;
const AXES = (axis: number, t: number, out: M) => eulerXyzToMatrix(axis === 0 ? t : 0, axis === 1 ? t : 0, axis === 2 ? t : 0, out);

/** One limb for TwoBoneLimbs: its joints, and its middle joint's hinge (axis, the sign of its bend, where it points at rest). */
interface Limb {
  upper: number;
  mid: number;
  end: number;
  /** the joint past `end` (the toes; an arm's wrist has none) */
  tip: number;
  axis: number;
  sign: number;
  poleLocal: number[];
}

/**
 * Legs and arms the way the procedural data makes them (training/humanx/data/procedural/ik.py `leg_ik`, `arm_ik`,
 * `two_bone`), which the tracking policy learnt from: the knee and the elbow bend about one hinge (x; y), the upper
 * joint turns the chain onto its target and pole, a knee points where the toes point, an elbow where the plan's elbow
 * is, and a sole is flat with the toes' yaw unless the plan lifts its heel about the toes (the data does where flat
 * would need more dorsiflexion than the ankle allows). Solved bone by bone instead (PoseIk's twist search), the
 * twists that positions leave open came out 2–25° from the data's angles at the hips, knees, ankles, shoulders and
 * elbows, and given the test clips themselves as plans the page's pipeline made the policy fail 73 of 126 clips, 47
 * with these limbs (bench/pipeline-clips.mjs; the clips' own angles: 18).
 */
class TwoBoneLimbs {
  private readonly legs: Limb[];
  private readonly arms: Limb[];
  private readonly m = Array.from({ length: 9 }, m3);
  private readonly e = new Float64Array(3);

  /**
   * @param toHinges PoseIk's: joint j's local rotation Wpᵀ·Wj as its hinge angles (of the two Euler readings the one
   * within its limits, clipped) into out[h..h+3), Wj made Wp times the clipped rotation
   */
  constructor(private readonly skel: Skeleton, private readonly toHinges: (j: number, Wp: M, Wj: M, out: Float64Array, h: number) => void) {
    const id = (n: string) => {
      const i = skel.jointNames.indexOf(n);
      if (i < 0) throw new Error(`${skel.file}: two-bone limbs need a joint "${n}"`);
      return i;
    };
    this.legs = ['left', 'right'].map((s) => ({
      upper: id(`${s}_hip`), mid: id(`${s}_knee`), end: id(`${s}_ankle`), tip: id(`${s}_foot`), axis: 0, sign: 1, poleLocal: [0, 0, 1],
    }));
    // the elbow flexes the forearm toward the upper arm's rest +z, so the elbow itself sticks out to −z
    this.arms = ['left', 'right'].map((s) => ({
      upper: id(`${s}_shoulder`), mid: id(`${s}_elbow`), end: id(`${s}_wrist`), tip: -1, axis: 1, sign: s === 'left' ? -1 : 1, poleLocal: [0, 0, -1],
    }));
  }

  private off(j: number): number[] {
    const o = this.skel.offsets;
    return [o[3 * j], o[3 * j + 1], o[3 * j + 2]];
  }

  private lim(j: number, a: number): [number, number] {
    const k = 2 * (3 * (j - 1) + a), l = this.skel.limits;
    return [l[k], l[k + 1]];
  }

  private clipTo(j: number, e: ArrayLike<number>, out: Float64Array, h: number): void {
    for (let a = 0; a < 3; a++) {
      const [lo, hi] = this.lim(j, a);
      out[h + a] = Math.min(hi, Math.max(lo, e[a]));
    }
  }

  /**
   * The limbs of the pose at pos[po], whose joints' world rotations PoseIk has solved into W: hinge angles into
   * out[o + 7 + 3 (j − 1)] for each limb joint j, and their world rotations into W again.
   */
  solve(pos: ArrayLike<number>, po: number, W: M[], out: Float64Array, o: number): void {
    const at = (j: number) => [pos[po + 3 * j], pos[po + 3 * j + 1], pos[po + 3 * j + 2]];
    const h = (j: number) => o + 7 + 3 * (j - 1);
    for (const leg of this.legs) this.leg(leg, at, W, out, h);
    for (const arm of this.arms) {
      const sh = at(arm.upper), wr = at(arm.end), el = at(arm.mid);
      // the pole: the plan's elbow off the shoulder–wrist line (a straight arm has none: PoseIk's answer stays)
      const d = unit([wr[0] - sh[0], wr[1] - sh[1], wr[2] - sh[2]]), u = [el[0] - sh[0], el[1] - sh[1], el[2] - sh[2]];
      const along = u[0] * d[0] + u[1] * d[1] + u[2] * d[2], pole = [u[0] - along * d[0], u[1] - along * d[1], u[2] - along * d[2]];
      if (Math.hypot(pole[0], pole[1], pole[2]) < 0.01) continue;
      const parent = W[this.skel.parents[arm.upper]];
      const shoulder = apply(parent, this.off(arm.upper), [0, 0, 0]);
      const pp = at(this.skel.parents[arm.upper]);
      for (let i = 0; i < 3; i++) shoulder[i] += pp[i];
      this.twoBone(arm, parent, shoulder, wr, pole, out, h(arm.upper), h(arm.mid));
      this.chain(parent, [arm.upper, arm.mid, arm.end], W, out, h);
    }
  }

  /** World rotations down a chain from the angles written (the end keeps the angles PoseIk gave it). */
  private chain(parent: M, joints: number[], W: M[], out: Float64Array, h: (j: number) => number): void {
    const A = this.m[8];
    for (const j of joints) {
      eulerXyzToMatrix(out[h(j)], out[h(j) + 1], out[h(j) + 2], A);
      mul(parent, A, W[j]);
      parent = W[j];
    }
  }

  private leg(l: Limb, at: (j: number) => number[], W: M[], out: Float64Array, h: (j: number) => number): void {
    const [footRot, F, A, shank, T] = this.m;
    const e = this.e, R = W[0];
    const root = at(0), ak = at(l.end), toes = at(l.tip), toeOff = this.off(l.tip);
    const hipPos = apply(R, this.off(l.upper), [0, 0, 0]).map((v, i) => v + root[i]);
    // the foot's yaw and pitch: where the plan's toes are from its ankle, less where they are in the rest pose
    const u = [toes[0] - ak[0], toes[1] - ak[1], toes[2] - ak[2]];
    const yaw = Math.atan2(u[0], u[2]) - Math.atan2(toeOff[0], toeOff[2]);
    eulerXyzToMatrix(0, -yaw, 0, T);
    const v = apply(T, u, [0, 0, 0]);
    // a heel lifted about the toes (the data's toe-off) pitches the foot down; otherwise the sole is flat
    const lift = Math.atan2(toeOff[1], toeOff[2]) - Math.atan2(v[1], v[2]), pitch = lift > MIN_TOE_OFF ? lift : 0;
    eulerXyzToMatrix(0, yaw, 0, T);
    eulerXyzToMatrix(pitch, 0, 0, A);
    mul(T, A, footRot);
    this.twoBone(l, R, hipPos, ak, [Math.sin(yaw), 0, Math.cos(yaw)], out, h(l.upper), h(l.mid));
    eulerXyzToMatrix(out[h(l.upper)], out[h(l.upper) + 1], out[h(l.upper) + 2], A);
    mul(R, A, F);
    AXES(l.axis, out[h(l.mid) + l.axis], A);
    mul(F, A, shank);
    tmul(shank, footRot, A);
    matToEuler(A, e, 0);
    this.clipTo(l.end, e, out, h(l.end));
    out.fill(0, h(l.tip), h(l.tip) + 3);
    out[h(l.tip)] = -pitch; // the toes stay flat on the floor
    this.chain(R, [l.upper, l.mid, l.end, l.tip], W, out, h);
  }

  /**
   * The upper joint's angles (toHinges) and the middle joint's single hinge that put the end joint at `target` (world)
   * with the middle joint towards `pole` (world), the upper joint at `upperPos` under a parent turned by R.
   */
  private twoBone(l: Limb, R: M, upperPos: number[], target: number[], pole: number[], out: Float64Array, hu: number, hm: number): void {
    const [rest, F, A] = this.m.slice(5);
    const o1 = this.off(l.mid), o2 = this.off(l.end), d = [0, 0, 0], pl = [0, 0, 0];
    // in the parent's frame (Rᵀ v)
    const local = (v: number[], r: number[]) => {
      for (let i = 0; i < 3; i++) r[i] = R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2];
      return r;
    };
    local([target[0] - upperPos[0], target[1] - upperPos[1], target[2] - upperPos[2]], d);
    local(pole, pl);
    const n1 = Math.hypot(o1[0], o1[1], o1[2]), n2 = Math.hypot(o2[0], o2[1], o2[2]), full = n1 + n2;
    const dist = Math.min(0.995 * full, Math.max(0.25 * full, Math.hypot(d[0], d[1], d[2])));
    // the hinge angle that makes |o1 + R_axis(θ) o2| = dist
    const [i, j] = [[1, 2], [2, 0], [0, 1]][l.axis];
    const k = o1[l.axis] * o2[l.axis], a = o1[i] * o2[i] + o1[j] * o2[j], b = o1[j] * o2[i] - o1[i] * o2[j];
    const c = (dist * dist - n1 * n1 - n2 * n2 - 2 * k) / (2 * Math.hypot(a, b));
    const [lo, hi] = this.lim(l.mid, l.axis);
    const theta = Math.min(hi, Math.max(lo, Math.atan2(b, a) + l.sign * Math.acos(Math.max(-1, Math.min(1, c)))));
    AXES(l.axis, theta, A);
    const o2r = apply(A, o2, [0, 0, 0]);
    // the chain's rest frame (reach axis, pole) onto the wanted one
    frameOf([o1[0] + o2r[0], o1[1] + o2r[1], o1[2] + o2r[2]], l.poleLocal, rest);
    frameOf(d, pl, F);
    mul(F, transpose(rest, A), rest);
    this.toHinges(l.upper, R, mul(R, rest, F), out, hu);
    out.fill(0, hm, hm + 3);
    out[hm + l.axis] = theta;
  }
}

/** Orthonormal frame (columns, row-major) whose first axis is `primary` and second lies toward `secondary`. */
function frameOf(primary: number[], secondary: number[], out: M): M {
  const e1 = unit(primary), s = secondary[0] * e1[0] + secondary[1] * e1[1] + secondary[2] * e1[2];
  const e2 = unit([secondary[0] - s * e1[0], secondary[1] - s * e1[1], secondary[2] - s * e1[2]]);
  const e3 = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
  for (let r = 0; r < 3; r++) {
    out[3 * r] = e1[r];
    out[3 * r + 1] = e2[r];
    out[3 * r + 2] = e3[r];
  }
  return out;
}

function transpose(A: M, out: M): M {
  for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) out[3 * j + i] = A[3 * i + j];
  return out;
}

/** Positions → reference frames for one person; reusable (allocates once per skeleton). */
export class PoseIk {
  private readonly children: number[][];
  private readonly restDir: number[][];
  private readonly defaults: M[];
  private readonly W: M[];
  private readonly tmpA = m3();
  private readonly tmpB = m3();
  private readonly tmpC = m3();
  private readonly local = m3();
  private readonly angles = new Float64Array(3);
  private readonly tmpTwist = m3();
  private readonly scratch = new Float64Array(3);
  private readonly v = [0, 0, 0];
  /** per joint: the twist chosen for the previous pose (warm start) */
  private readonly lastTwist: Float64Array;
  /** per joint: the cost that twist reached (a warm start no worse than it needs no full search) */
  private readonly lastCost: Float64Array;
  private readonly limbs: TwoBoneLimbs | null;

  constructor(private readonly skel: Skeleton, private readonly opts: IkOptions = {}) {
    this.limbs = opts.twoBoneLimbs ? new TwoBoneLimbs(skel, (j, Wp, Wj, out, h) => this.toHinges(j, Wp, Wj, out, h)) : null;
    const J = skel.nJoints;
    this.children = Array.from({ length: J }, () => []);
    for (let j = 1; j < J; j++) this.children[skel.parents[j]].push(j);
    this.restDir = Array.from({ length: J }, (_, j) => unit([skel.offsets[3 * j], skel.offsets[3 * j + 1], skel.offsets[3 * j + 2]]));
    this.defaults = Array.from({ length: J }, (_, j) => {
      const d = m3();
      if (j === 0) return axisAngle([1, 0, 0], 0, d);
      eulerXyzToMatrix(skel.defaultPose[3 * (j - 1)], skel.defaultPose[3 * (j - 1) + 1], skel.defaultPose[3 * (j - 1) + 2], d);
      return d;
    });
    this.W = Array.from({ length: J }, m3);
    this.lastTwist = new Float64Array(J);
    this.lastCost = new Float64Array(J);
  }

  /**
   * pos: nJoints × 3 world positions at pos[po]; writes root pos 3, root quat 4 (w,x,y,z),
   * hinges nHinges into out[o..o + 7 + nHinges); optional world rotations (nJoints × 9).
   */
  solve(pos: ArrayLike<number>, po: number, out: Float64Array, o: number, worldRot?: Float64Array): void {
    const { skel, children, restDir, W } = this;
    const J = skel.nJoints;
    const dir = (from: number, to: number) =>
      unit([pos[po + 3 * to] - pos[po + 3 * from], pos[po + 3 * to + 1] - pos[po + 3 * from + 1], pos[po + 3 * to + 2] - pos[po + 3 * from + 2]]);
    out[o] = pos[po];
    out[o + 1] = pos[po + 1];
    out[o + 2] = pos[po + 2];
    for (let j = 0; j < J; j++) {
      const kids = children[j], p = skel.parents[j];
      const base = j === 0 ? this.defaults[0] : mul(W[p], this.defaults[j], this.tmpA);
      if (kids.length >= 2) {
        hornRotation(kids.map((c) => restDir[c]), kids.map((c) => dir(j, c)), W[j]);
      } else if (kids.length === 1) {
        this.alignWithTwist(j, kids[0], base, dir, W[j]);
      } else {
        W[j].set(base);
      }
      if (j === 0) matToQuat(W[0], out, o + 3);
      else this.toHinges(j, W[p], W[j], out, o + 7 + 3 * (j - 1));
    }
    this.limbs?.solve(pos, po, W, out, o);
    if (worldRot) for (let j = 0; j < J; j++) worldRot.set(W[j], 9 * j);
  }

  /**
   * local = Wpᵀ·Wj → Euler, clipped; Wj becomes Wp·local(clipped). A rotation has two
   * Rx·Ry·Rz readings, (a, b, c) and (a ± π, π − b, c ± π); limits such as the shoulder's
   * reach past |b| = π/2, so the one needing less clipping is kept. Returns the clipping (rad).
   */
  private toHinges(j: number, Wp: M, Wj: M, out: Float64Array, h: number): number {
    tmul(Wp, Wj, this.local);
    const e = this.angles;
    matToEuler(this.local, e, 0);
    const wrap = (x: number) => (x > Math.PI ? x - 2 * Math.PI : x < -Math.PI ? x + 2 * Math.PI : x);
    const alt = [wrap(e[0] + Math.PI), wrap(Math.PI - e[1]), wrap(e[2] + Math.PI)];
    let clipped = 0;
    if (this.opts.clip !== false) {
      const lim = this.skel.limits, k = 3 * (j - 1);
      const excess = (v: ArrayLike<number>) => {
        let s = 0;
        for (let a = 0; a < 3; a++) s += Math.max(0, lim[2 * (k + a)] - v[a], v[a] - lim[2 * (k + a) + 1]);
        return s;
      };
      const pick = excess(alt) < excess(e) ? alt : e;
      for (let a = 0; a < 3; a++) {
        const v = Math.min(lim[2 * (k + a) + 1], Math.max(lim[2 * (k + a)], pick[a]));
        clipped += Math.abs(v - pick[a]);
        out[h + a] = v;
      }
    } else out.set(e, h);
    eulerXyzToMatrix(out[h], out[h + 1], out[h + 2], this.local);
    mul(Wp, this.local, Wj);
    return clipped;
  }

  /**
   * One-child joint: aim the bone at the child, then choose the twist about it that keeps
   * the aim within the limits and lets the child (again twisting about its own bone if it
   * must) aim at the grandchild within its limits.
   */
  private alignWithTwist(j: number, c: number, base: M, dir: (a: number, b: number) => number[], out: M): void {
    const d = dir(j, c);
    const aim = mul(minimalRotation(apply(base, this.restDir[c], [0, 0, 0]), d, this.tmpB), base, m3());
    const grand = this.children[c];
    const p = this.skel.parents[j];
    const Wp = j === 0 ? this.defaults[0] : this.W[p];
    const Wj = m3(), Wc = m3();
    const target = grand.length ? dir(c, grand[0]) : null;
    const targets = grand.map((g) => dir(c, g));
    const cost = (theta: number): number => {
      const e = this.aimError(j, Wp, aim, d, this.restDir[c], theta, Wj);
      if (!target) return e + 1e-3 * Math.abs(theta);
      if (grand.length >= 2) {
        // the child is fixed by all its children (Horn); its clipped aim at them is the cost
        hornRotation(grand.map((g) => this.restDir[g]), targets, Wc);
        this.toHinges(c, Wj, Wc, this.scratch, 0);
        let ec = 0;
        for (let k = 0; k < grand.length; k++) {
          const v = apply(Wc, this.restDir[grand[k]], this.v);
          ec += Math.hypot(v[0] - targets[k][0], v[1] - targets[k][1], v[2] - targets[k][2]);
        }
        return e + ec + 1e-3 * Math.abs(theta);
      }
      mul(Wj, this.defaults[c], this.tmpA);
      const cAim = mul(minimalRotation(apply(this.tmpA, this.restDir[grand[0]], [0, 0, 0]), target, this.tmpB), this.tmpA, this.tmpC);
      let ec = this.aimError(c, Wj, cAim, target, this.restDir[grand[0]], 0, Wc);
      // only a child that misses its aim needs its own twist searched
      for (let k = 0; k < CHILD_TWISTS && ec > GOOD; k++)
        ec = Math.min(ec, this.aimError(c, Wj, cAim, target, this.restDir[grand[0]], -Math.PI + (2 * Math.PI * (k + 0.5)) / CHILD_TWISTS, Wc));
      // a small preference for little twist breaks ties between equally good twists
      return e + ec + 1e-3 * Math.abs(theta);
    };
    const N = 16;
    // consecutive frames are alike: start from the previous frame's twist and search the
    // whole circle only when that is no longer good
    let best = this.lastTwist[j], bestCost = cost(best);
    if (bestCost <= GOOD + 1e-3 * Math.abs(best)) {
      // still good: keep it (refining a twist that already aims within GOOD is where most of the time went)
      this.lastCost[j] = bestCost;
      mul(axisAngle(d, best, this.tmpA), aim, out);
      return;
    }
    // no worse than the previous frame managed: only refine nearby
    let span = 0.25;
    if (bestCost > this.lastCost[j] + WORSE) {
      const c0 = cost(0);
      if (c0 <= bestCost) [best, bestCost] = [0, c0];
      span = (1.5 * Math.PI) / N;
      for (let i = 1; i < N; i++) {
        const th = -Math.PI + (2 * Math.PI * i) / N;
        const cc = cost(th);
        if (cc < bestCost) [best, bestCost] = [th, cc];
      }
    }
    // golden-section refinement around the best so far
    let lo = best - span, hi = best + span;
    const gr = (Math.sqrt(5) - 1) / 2;
    let x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo), f1 = cost(x1), f2 = cost(x2);
    for (let it = 0; it < 12; it++) {
      if (f1 < f2) { hi = x2; x2 = x1; f2 = f1; x1 = hi - gr * (hi - lo); f1 = cost(x1); }
      else { lo = x1; x1 = x2; f1 = f2; x2 = lo + gr * (hi - lo); f2 = cost(x2); }
    }
    if (Math.min(f1, f2) < bestCost) [best, bestCost] = f1 < f2 ? [x1, f1] : [x2, f2];
    this.lastTwist[j] = best;
    this.lastCost[j] = bestCost;
    mul(axisAngle(d, best, this.tmpA), aim, out);
  }

  /** Twists `aim` by theta about d, clips it as joint j's local rotation (into Wj) and returns how far its bone then misses d. */
  private aimError(j: number, Wp: M, aim: M, d: number[], rest: number[], theta: number, Wj: M): number {
    mul(axisAngle(d, theta, this.tmpTwist), aim, Wj);
    if (j !== 0) this.toHinges(j, Wp, Wj, this.scratch, 0);
    const v = apply(Wj, rest, this.v);
    return Math.hypot(v[0] - d[0], v[1] - d[1], v[2] - d[2]);
  }
}

/** Twists tried for a child whose shortest aim would leave its limits. */
const CHILD_TWISTS = 8;
/** A twist whose aim misses by less than this (unit-vector distance, summed) needs no new search. */
const GOOD = 2e-3;
/** A warm start this much worse than the previous frame's result gets the full-circle search again. */
const WORSE = 0.02;
