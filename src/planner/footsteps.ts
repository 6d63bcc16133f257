/**
 * Steps under a plan whose feet glide.
 *
 * The shipped planner walks the reactor's pelvis but slides its feet over the floor: walking up for a
 * handshake its ankles never rose above 8 cm while the pelvis moved at 0.7–1.4 m/s (the procedural
 * walks it learnt from lift them 14–18 cm), with 2, 4 or 10 DDIM steps alike. A simulated body cannot
 * slide its feet: the root assist dragged the pelvis along the plan, the feet stayed behind, and the
 * body ended leaning on its toes. So the plan's legs are replaced by steps: the actor's procedural
 * gait (src/actor/gait.ts) walks the plan's pelvis path from where the history's feet stand, and
 * two-bone IK puts each leg on its foot; in the reference the body bobs down with the steps (up to 4.5 cm,
 * bobDown). The rest is the planner's: pelvis path and height, spine, arms and head.
 *
 * A foot in the air when a plan begins is put down where it is (the gait's swing does not carry over
 * from one plan to the next); the physics' 5-frame cross-fade between plans smooths that.
 *
 * A plan that steps on its own legs keeps them (walkable: no foot slides, the pelvis stays over the feet): the
 * gait's steps under the data's own walks, bows and reaches, which do not slide, made the policy fail there.
 *
 * A plan that does not step keeps its own legs, except a foot that creeps off the floor: a few cm up is no
 * gesture, but the plans continue it (the history is their own posture), so a still reactor's ankle rose 3 cm
 * in 5 s in the page, and the simulated body, made to stand on one leg, fell (scripts/replay-stream.py).
 *
 * The reference's feet are not the plan's, though: the IK (src/planner/ik.ts) keeps the plan's bone directions
 * with the skeleton's lengths and hips, which leave a planted ankle ~1 cm off the floor either way (the planner's
 * bodies are not the page's). groundFeet puts a standing plan's feet on the floor for the IK only: legs changed
 * in the plan itself, which is the planner's next history, weakened its answers (in the page's closed-loop
 * tests "wave back" failed, its plans' wrists 0.6–0.8 m below the head).
 */

import * as THREE from 'three';
import { SIDES, type Side } from '../actor/body';
import { Gait } from '../actor/gait';
import { twoBoneIK } from '../actor/ik';
import { offsetOf } from '../actor/pose';
import type { Skeleton } from '../core/skeleton';
import { rootRotation } from './ik';

const UP = new THREE.Vector3(0, 1, 0);
const FORWARD = new THREE.Vector3(0, 0, 1);
/** m above a planted ankle: a non-stepping plan's foot up to this high is put back on the floor (higher: a lift it means) */
const CREEP_M = 0.05;
/** a plan's foot lower than GLIDE_LOW_M over the floor and faster than GLIDE_MPS (m/s) slides (walkable) */
const GLIDE_LOW_M = 0.01;
const GLIDE_MPS = 0.3;
/** m: a plan's pelvis farther than this over the floor from its feet's midpoint has left its feet behind (walkable) */
const REACH_M = 0.3;
/** m: a plan's foot that moves this far over the floor and comes down again takes a step (pinFeet, groundFeet leave it) */
const STEP_MOVE_M = 0.03;
/** m: and from this high (below it the plan's own leg stays) */
const CREEP_FROM_M = 0.005;
/** m: a standing reference's ankle this far off the floor, up or down, is put on it (groundFeet) */
const FLOOR_M = 0.001;
/** share of a leg's length (thigh + shin) it may stretch to toward its ankle's target: straighter, the frame is lowered (lowerToReach) */
const REACH_SHARE = 0.999;
/**
 * The gait's feet this many times as far apart as the hips (11.8 cm either side of the path for the 1.7 m body). With
 * steps under the hips, as the data's (and the IK's defaults narrowed with them), the quality gate fell more: 3.5
 * against 2.7 stand-ups a minute over seeds 0-39 of bench/gate-node.mjs (session 35). 4/3 is about what the standing
 * pose's 2 degrees of hip abduction gave before.
 */
export const STEP_WIDTH = 4 / 3;
/** floats per plan frame in FootSteps' track: both ankles (2 × 3), both foot yaws, the bob, the pelvis's heading */
const TRACK = 10;

interface Leg {
  hip: number;
  knee: number;
  ankle: number;
  foot: number;
}

export class FootSteps {
  private readonly gait: Gait;
  private readonly legs: Record<Side, Leg>;
  private readonly u: Record<Side, { thigh: THREE.Vector3; shin: THREE.Vector3; foot: THREE.Vector3 }>;
  private readonly ankle: Record<Side, THREE.Vector3> = { left: new THREE.Vector3(), right: new THREE.Vector3() };
  private readonly yaw: Record<Side, number> = { left: 0, right: 0 };
  private readonly qHip = new THREE.Quaternion();
  private readonly qKnee = new THREE.Quaternion();
  private readonly qFoot = new THREE.Quaternion();
  private readonly v = new THREE.Vector3();
  private readonly hip = new THREE.Vector3();
  private readonly pole = new THREE.Vector3();
  private readonly reached = new THREE.Vector3();
  private readonly shift = new THREE.Vector3();
  private readonly solvedHip = new THREE.Vector3();
  /** per plan frame: the root's rotation as the IK will fit it (groundFeet) */
  private rootRots = new Float64Array(0);
  /** per plan frame (TRACK floats): the gait's ankles (2 × 3), foot yaws (2), bob and the pelvis's heading */
  private track = new Float64Array(0);
  /** per foot: the last apply()'s plan takes a step with it (walking), which pinFeet and groundFeet leave as it is */
  private readonly ownStep: Record<Side, boolean> = { left: false, right: false };
  /** a planted ankle's height (the rest pose's, feet flat) */
  private readonly stand: number;

  /**
   * @param opts twoBoneLimbs: the IK that turns the IK's copy into the reference solves legs onto their ankles
   *   (PoseIk's twoBoneLimbs), not along their bone directions; groundFeet then writes a grounded ankle where it is
   *   to go instead of moved by the plan's hip minus the reference's (which two-bone legs would reach, feet and all)
   */
  constructor(private readonly skel: Skeleton, private readonly opts: { twoBoneLimbs?: boolean } = {}) {
    const id = (n: string) => {
      const i = skel.jointNames.indexOf(n);
      if (i < 0) throw new Error(`${skel.file}: footsteps need a joint "${n}"`);
      return i;
    };
    const leg = (s: Side): Leg => ({ hip: id(`${s}_hip`), knee: id(`${s}_knee`), ankle: id(`${s}_ankle`), foot: id(`${s}_foot`) });
    this.legs = { left: leg('left'), right: leg('right') };
    const u = (l: Leg) => ({ thigh: offsetOf(skel, l.knee), shin: offsetOf(skel, l.ankle), foot: offsetOf(skel, l.foot) });
    this.u = { left: u(this.legs.left), right: u(this.legs.right) };
    // feet STEP_WIDTH times as far apart as the hips, planted as low as the rest pose's
    const L = this.legs.left;
    this.stand = skel.rest[3 * L.ankle + 1];
    this.gait = new Gait(STEP_WIDTH * Math.abs(skel.rest[3 * L.hip] - skel.rest[0]), this.stand);
  }

  /**
   * What the planner worker does to a plan before the IK: the plan's body on the floor (ground) and its walks on
   * steps (apply), both in `future`, the planner's next history; returns the IK's copy, bobbed down with its steps
   * (bobDown) or, if it did not step, with its standing feet on the floor as the reference will have them (groundFeet).
   */
  prepare(future: Float32Array | Float64Array, F: number, history: ArrayLike<number>, H: number, frameSize: number, offset: number): Float32Array | Float64Array {
    this.ground(future, F, frameSize, offset);
    const stepped = this.apply(future, F, history, H, frameSize, offset);
    const pose = future.slice();
    if (stepped) this.bobDown(pose, F, frameSize, offset);
    else this.groundFeet(pose, F, frameSize, offset);
    return pose;
  }

  /**
   * Rewrites the reactor's legs in `future` (F frames of `frameSize` floats, the reactor's J × 3 joints
   * at `offset` in each) as steps along its pelvis path, starting from the feet of the last frame of
   * `history` (same layout, H frames). A plan in which no foot needs a step keeps its own legs: the
   * history the planner is sent is its own plans' posture (history.ts), and standing legs of IK's
   * instead of its own weakened its answers (the wave back's wrist over the head: 0.16–0.18 m → 0.00–0.12 m
   * in the page); a foot creeping up in it goes back on the floor (pinFeet). Returns whether it stepped (then
   * bobDown makes the IK's copy).
   */
  apply(future: Float32Array | Float64Array, F: number, history: ArrayLike<number>, H: number, frameSize: number, offset: number): boolean {
    const g = this.gait, fps = this.skel.fps;
    const last = (H - 1) * frameSize + offset, before = Math.max(0, H - 2) * frameSize + offset;
    const at = (a: ArrayLike<number>, o: number, j: number, out: THREE.Vector3) => out.set(a[o + 3 * j], a[o + 3 * j + 1], a[o + 3 * j + 2]);
    const pelvis = at(history, last, 0, new THREE.Vector3());
    const vel = at(history, before, 0, new THREE.Vector3()).sub(pelvis).multiplyScalar(-fps).setY(0);
    for (const s of SIDES) {
      const l = this.legs[s];
      at(history, last, l.ankle, this.ankle[s]);
      at(history, last, l.foot, this.v).sub(this.ankle[s]);
      this.yaw[s] = Math.atan2(this.v.x, this.v.z);
    }
    g.plant(this.ankle, this.yaw, pelvis, vel);
    // the gait first (per frame: both ankles, both yaws, the bob, the heading), then the legs if it stepped
    const n = TRACK;
    if (this.track.length < n * F) this.track = new Float64Array(n * F);
    const k = this.track;
    let stepped = false;
    for (let t = 0; t < F; t++) {
      const o = t * frameSize + offset, heading = this.heading(future, o);
      g.update(1 / fps, at(future, o, 0, pelvis), heading, this.ankle, this.yaw);
      stepped ||= g.stepping;
      SIDES.forEach((s, i) => {
        this.ankle[s].toArray(k, n * t + 3 * i);
        k[n * t + 6 + i] = this.yaw[s];
      });
      k[n * t + 8] = g.bob();
      k[n * t + 9] = heading;
    }
    for (const s of SIDES) this.ownStep[s] = this.walking(future, F, frameSize, offset, s);
    if (!stepped || this.walkable(future, F, history, H, frameSize, offset)) {
      this.pinFeet(future, F, frameSize, offset);
      return false;
    }
    this.placeLegs(future, F, frameSize, offset, false);
    return true;
  }

  /**
   * Whether the plan's own legs can be walked: no foot slides over the floor (lower than GLIDE_LOW_M and faster than
   * GLIDE_MPS), and the pelvis stays over its feet (within REACH_M of their midpoint). Such a plan keeps its legs,
   * stepping or not: the gait's steps, put under the data's own walks, bows and reaches in place of their legs, made
   * the shipped policy fail 47 of the 126 test clips against 18 with their legs (bench/pipeline-clips.mjs, session 33).
   */
  private walkable(a: ArrayLike<number>, F: number, history: ArrayLike<number>, H: number, frameSize: number, offset: number): boolean {
    const fps = this.skel.fps, [l, r] = SIDES.map((s) => 3 * this.legs[s].ankle);
    for (let t = 0; t < F; t++) {
      const o = t * frameSize + offset;
      if (Math.hypot(a[o] - (a[o + l] + a[o + r]) / 2, a[o + 2] - (a[o + l + 2] + a[o + r + 2]) / 2) > REACH_M) return false;
      // from the history's last frame into the plan's first, then frame to frame
      const [p, po] = t === 0 ? [history, (H - 1) * frameSize + offset] : [a, o - frameSize];
      for (const j of [l, r]) {
        const speed = Math.hypot(a[o + j] - p[po + j], a[o + j + 2] - p[po + j + 2]) * fps;
        // (a plan whose feet start off the history's, moved to a displaced body, slides them too)
        if (a[o + j + 1] - this.stand < GLIDE_LOW_M && speed > GLIDE_MPS) return false;
      }
    }
    return true;
  }

  /**
   * For the IK's input, a copy of the plan that apply() just stepped: the whole body as low as the gait's bob (and
   * lower where the legs would not reach the steps, lowerToReach), the legs solved again onto the same steps. A
   * pelvis held at standing height cannot reach a long step (walking at
   * 1.2 m/s the simulated head sank to 0.86 × standing without it, 0.94 with it). The bob stays out of the plan
   * itself, the planner's next history: the next plan continued the lowered body and its steps lowered it again,
   * 1.5–4.5 cm a plan while walking, and in the page's minute of puppeting the plans' pelvis sank from 0.95 to
   * 0.54 m and stayed down.
   */
  bobDown(a: Float32Array | Float64Array, F: number, frameSize: number, offset: number): void {
    this.placeLegs(a, F, frameSize, offset, true);
  }

  /** Each frame's legs onto the gait's ankles of the last apply() (`track`), the body first lowered by its bob if `bob`. */
  private placeLegs(a: Float32Array | Float64Array, F: number, frameSize: number, offset: number, bob: boolean): void {
    const k = this.track, n = TRACK;
    if (bob) this.fitRoots(a, F, frameSize, offset);
    for (let t = 0; t < F; t++) {
      const o = t * frameSize + offset;
      if (bob) {
        for (let j = 0; j < this.skel.nJoints; j++) a[o + 3 * j + 1] -= k[n * t + 8];
        this.lowerToReach(a, o, t, SIDES.map((s, i) => [s, k[n * t + 3 * i], k[n * t + 3 * i + 1], k[n * t + 3 * i + 2]]));
      }
      SIDES.forEach((s, i) => {
        this.ankle[s].fromArray(k, n * t + 3 * i);
        this.yaw[s] = k[n * t + 6 + i];
        this.placeLeg(a, o, s, k[n * t + 9]);
      });
    }
  }

  /**
   * Puts the plan's body on the floor: each frame moved up or down so that its lower ankle stands where a planted
   * one does. The planner's pelvis height is its own (anchorReactor moves a plan over the floor only), and since
   * its history is its own posture nothing held it there: in the page's minute of puppeting the plans rose,
   * feet and all, until the ankles were 11 cm up at 44 s and 0.3 m up at 58 s, and the body, made to stand on air, fell.
   */
  ground(a: Float32Array | Float64Array, F: number, frameSize: number, offset: number): void {
    const [l, r] = SIDES.map((s) => 3 * this.legs[s].ankle + 1);
    for (let t = 0; t < F; t++) {
      const o = t * frameSize + offset, dy = this.stand - Math.min(a[o + l], a[o + r]);
      for (let j = 0; j < this.skel.nJoints; j++) a[o + 3 * j + 1] += dy;
    }
  }

  /**
   * Whether side s's foot takes a step in the plan: it moves over the floor by more than STEP_MOVE_M and is down
   * again by the plan's end (a creep rises and stays up).
   */
  private walking(a: ArrayLike<number>, F: number, frameSize: number, offset: number, s: Side): boolean {
    const j = offset + 3 * this.legs[s].ankle, end = (F - 1) * frameSize + j;
    if (a[end + 1] - this.stand > GLIDE_LOW_M) return false;
    for (let t = 1; t < F; t++) {
      const o = t * frameSize + j;
      if (Math.hypot(a[o] - a[j], a[o + 2] - a[j + 2]) > STEP_MOVE_M) return true;
    }
    return false;
  }

  /**
   * Each foot that a non-stepping plan lifts by CREEP_FROM_M–CREEP_M: on the floor under the plan's ankle, its yaw
   * kept; not a foot that takes a step (ownStep), whose low steps (the data turns on the spot 4 cm up) would slide.
   */
  private pinFeet(a: Float32Array | Float64Array, F: number, frameSize: number, offset: number): void {
    for (const s of SIDES) {
      const l = this.legs[s];
      let lift = -Infinity;
      for (let t = 0; t < F; t++) lift = Math.max(lift, a[t * frameSize + offset + 3 * l.ankle + 1] - this.stand);
      if (!(lift > CREEP_FROM_M && lift <= CREEP_M) || this.ownStep[s]) continue;
      for (let t = 0; t < F; t++) {
        const o = t * frameSize + offset;
        this.putDown(a, o, s, Math.min(a[o + 3 * l.ankle + 1], this.stand));
      }
    }
  }

  /**
   * For the IK's input, a copy of a plan that did not step: each foot that the reference would have off the floor
   * (by more than FLOOR_M, and never up by more than CREEP_M: higher is a lift the plan means; nor a foot that the
   * plan steps with, see pinFeet) goes on the floor under the plan's ankle, its yaw kept, the leg solved from the hip
   * where the reference will have it and written moved by the plan's hip minus that one, so that the IK's bone
   * directions rebuild it there (two-bone legs reach it as written). A frame whose legs cannot reach their targets
   * from there is lowered first (lowerToReach).
   */
  groundFeet(a: Float32Array | Float64Array, F: number, frameSize: number, offset: number): void {
    this.fitRoots(a, F, frameSize, offset);
    const grounded: Side[] = [];
    for (const s of SIDES) {
      let lift = -Infinity, off = 0;
      for (let t = 0; t < F; t++) {
        const dev = this.solvedAnkleHeight(a, t * frameSize + offset, s, t) - this.stand;
        lift = Math.max(lift, dev);
        off = Math.max(off, Math.abs(dev));
      }
      if (off > FLOOR_M && lift <= CREEP_M && !this.ownStep[s]) grounded.push(s);
    }
    for (let t = 0; t < F; t++) {
      const o = t * frameSize + offset;
      // every foot: a grounded one on the floor, the others (lifted, or stepping on their own) where the plan has them
      this.lowerToReach(a, o, t, SIDES.map((s) => {
        const ak = o + 3 * this.legs[s].ankle;
        return [s, a[ak], grounded.includes(s) ? this.stand : a[ak + 1], a[ak + 2]];
      }));
      for (const s of grounded) this.putDown(a, o, s, this.stand, this.solveHip(a, o, s, t));
    }
  }

  /** Per plan frame: the root's rotation as the IK will fit it (rootRots), for solveHip. */
  private fitRoots(a: ArrayLike<number>, F: number, frameSize: number, offset: number): void {
    if (this.rootRots.length < 9 * F) this.rootRots = new Float64Array(9 * F);
    for (let t = 0; t < F; t++) rootRotation(this.skel, a, t * frameSize + offset, this.rootRots.subarray(9 * t, 9 * t + 9));
  }

  /**
   * Lowers the frame at a[o] (plan frame t) as far as it takes for each leg, from the hip where the reference will
   * have it, to reach its ankle's target (x, y, z) no straighter than REACH_SHARE of its length. The planner's
   * legs are not the simulated body's: its standing pelvis rose to 1.01 m in the page's idle minute, from where the
   * body's legs end 5 cm over the floor, and the body, given a reference standing on air, fell (bench/gate-node.mjs
   * --idle, session 34).
   */
  private lowerToReach(a: Float32Array | Float64Array, o: number, t: number, feet: [Side, number, number, number][]): void {
    let drop = 0;
    for (const [s, x, y, z] of feet) {
      const hip = this.solveHip(a, o, s, t), u = this.u[s];
      const reach = REACH_SHARE * (u.thigh.length() + u.shin.length()), across = Math.hypot(x - hip.x, z - hip.z);
      drop = Math.max(drop, hip.y - y - Math.sqrt(Math.max(0, reach * reach - across * across)));
    }
    if (drop > 0) for (let j = 0; j < this.skel.nJoints; j++) a[o + 3 * j + 1] -= drop;
  }

  /** Side s's ankle in the frame at a[o] moved to height y straight below or above it, its foot's yaw kept, the leg re-solved (placeLeg, from `from`). */
  private putDown(a: Float32Array | Float64Array, o: number, s: Side, y: number, from?: THREE.Vector3): void {
    const l = this.legs[s], ak = o + 3 * l.ankle, ft = o + 3 * l.foot;
    this.ankle[s].set(a[ak], y, a[ak + 2]);
    this.yaw[s] = Math.atan2(a[ft] - a[ak], a[ft + 2] - a[ak + 2]);
    this.placeLeg(a, o, s, this.heading(a, o), from);
  }

  /** Where the reference will have side s's hip in frame t at a[o] (into solvedHip): the pelvis, its fitted rotation (rootRots), the skeleton's offset. */
  private solveHip(a: ArrayLike<number>, o: number, s: Side, t: number): THREE.Vector3 {
    const R = this.rootRots, r = 9 * t, off = this.skel.offsets, h = 3 * this.legs[s].hip;
    return this.solvedHip.set(
      a[o] + R[r] * off[h] + R[r + 1] * off[h + 1] + R[r + 2] * off[h + 2],
      a[o + 1] + R[r + 3] * off[h] + R[r + 4] * off[h + 1] + R[r + 5] * off[h + 2],
      a[o + 2] + R[r + 6] * off[h] + R[r + 7] * off[h + 1] + R[r + 8] * off[h + 2],
    );
  }

  /** The height the reference will give side s's ankle: from the solved hip along the plan's thigh and shin, skeleton lengths. */
  private solvedAnkleHeight(a: ArrayLike<number>, o: number, s: Side, t: number): number {
    const l = this.legs[s], u = this.u[s];
    const dy = (from: number, to: number, len: number) => {
      const x = a[o + 3 * to] - a[o + 3 * from], y = a[o + 3 * to + 1] - a[o + 3 * from + 1], z = a[o + 3 * to + 2] - a[o + 3 * from + 2];
      return (len * y) / Math.max(1e-9, Math.hypot(x, y, z));
    };
    return this.solveHip(a, o, s, t).y + dy(l.hip, l.knee, u.thigh.length()) + dy(l.knee, l.ankle, u.shin.length());
  }

  /** The pelvis's heading from its hips (0 faces +Z; left is +X). */
  private heading(a: ArrayLike<number>, o: number): number {
    const l = o + 3 * this.legs.left.hip, r = o + 3 * this.legs.right.hip;
    return Math.atan2(-(a[l + 2] - a[r + 2]), a[l] - a[r]);
  }

  /**
   * Knee, ankle and foot of one leg for its hip (as planned, or `from`: solved from there and written moved by the
   * plan's hip − `from`) and the gait's ankle target, foot flat; `heading`: the pelvis's.
   */
  private placeLeg(a: Float32Array | Float64Array, o: number, s: Side, heading: number, from?: THREE.Vector3): void {
    const l = this.legs[s], u = this.u[s], v = this.v;
    this.hip.set(a[o + 3 * l.hip], a[o + 3 * l.hip + 1], a[o + 3 * l.hip + 2]);
    this.shift.set(0, 0, 0);
    if (from) {
      if (!this.opts.twoBoneLimbs) this.shift.copy(this.hip).sub(from);
      this.hip.copy(from);
    }
    this.qFoot.setFromAxisAngle(UP, this.yaw[s]);
    // knees bend forward: towards where the body and the foot face
    this.pole.copy(FORWARD).applyAxisAngle(UP, heading).add(v.copy(FORWARD).applyQuaternion(this.qFoot));
    const reached = this.reached;
    twoBoneIK(this.hip, this.ankle[s], u.thigh, u.shin, FORWARD, this.pole, this.qHip, this.qKnee, reached);
    const put = (j: number, p: THREE.Vector3) => {
      a[o + 3 * j] = p.x + this.shift.x;
      a[o + 3 * j + 1] = p.y + this.shift.y;
      a[o + 3 * j + 2] = p.z + this.shift.z;
    };
    put(l.knee, v.copy(u.thigh).applyQuaternion(this.qHip).add(this.hip));
    put(l.ankle, reached);
    put(l.foot, v.copy(u.foot).applyQuaternion(this.qFoot).add(reached));
  }
}
