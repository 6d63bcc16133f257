/**
 * The planner's motion representation, the TypeScript twin of
 * training/humanx/planner/representation.py, driven by planner.json's layout.
 *
 * Poses are flat arrays of frames × 2 people × nJoints × 3, Y-up world metres,
 * person order from the sidecar's `people` (actor 0, reactor 1). A window is
 * expressed in the canonical frame of the reactor at its last history frame:
 * origin at its pelvis ground point, turned by its heading, so it stands at the
 * origin facing +Z. Features per person: root, local (joints minus pelvis),
 * their frame differences and the heading change; plus the 6×6 interaction field.
 */

import type { Skeleton } from '../core/skeleton';
import type { PlannerSidecar } from './sidecar';

/** Canonical frame: origin (x, z) on the floor and heading yaw about +Y (0 faces +Z). */
export interface CanonicalTransform {
  x: number;
  z: number;
  yaw: number;
}

export class Representation {
  readonly nJoints: number;
  readonly dim: number;
  /** floats per frame of a pose array (2 people) */
  readonly frameSize: number;
  private readonly hips: [number, number];
  private readonly shoulders: [number, number];
  private readonly fieldJoints: number[];
  private readonly actor: number;
  private readonly reactor: number;
  /** per person index: [root, local, local_vel, root_vel, yaw_rate] start offsets */
  private readonly slots: Record<string, number>[];

  constructor(readonly sidecar: PlannerSidecar, skel: Skeleton) {
    const idx = (n: string) => {
      const i = skel.jointNames.indexOf(n);
      if (i < 0) throw new Error(`${sidecar.file}: joint "${n}" is not in ${skel.file}`);
      return i;
    };
    this.nJoints = skel.nJoints;
    this.dim = sidecar.dim;
    this.frameSize = 2 * this.nJoints * 3;
    this.hips = [idx('left_hip'), idx('right_hip')];
    this.shoulders = [idx('left_shoulder'), idx('right_shoulder')];
    this.fieldJoints = sidecar.field.joints.map(idx);
    this.actor = sidecar.people.actor;
    this.reactor = sidecar.people.reactor;
    const L = sidecar.layout;
    const sizes: Record<string, number> = { root: 3, local: 3 * (this.nJoints - 1), local_vel: 3 * (this.nJoints - 1), root_vel: 3, yaw_rate: 1 };
    this.slots = [];
    for (const [person, p] of Object.entries(sidecar.people)) {
      const s: Record<string, number> = {};
      for (const name of sidecar.perPerson) {
        const [a, b] = L[`${person}.${name}`];
        if (sizes[name] === undefined || b - a !== sizes[name])
          throw new Error(`${sidecar.file}: feature ${person}.${name} has ${b - a} values; this skeleton (${this.nJoints} joints) needs ${sizes[name] ?? '(unknown feature)'}`);
        s[name] = a;
      }
      this.slots[p] = s;
    }
  }

  /** Heading (yaw about +Y) of one person's pose starting at pos[o]: atan2(-a_z, a_x), a = hips + shoulders across. */
  heading(pos: ArrayLike<number>, o: number): number {
    const [lh, rh] = this.hips, [ls, rs] = this.shoulders;
    const ax = pos[o + 3 * lh] - pos[o + 3 * rh] + pos[o + 3 * ls] - pos[o + 3 * rs];
    const az = pos[o + 3 * lh + 2] - pos[o + 3 * rh + 2] + pos[o + 3 * ls + 2] - pos[o + 3 * rs + 2];
    return Math.atan2(-az, ax);
  }

  /** The canonical transform of a window: the reactor at `frame` (the last history frame). */
  transform(world: ArrayLike<number>, frame: number): CanonicalTransform {
    const o = frame * this.frameSize + this.reactor * this.nJoints * 3;
    return { x: world[o], z: world[o + 2], yaw: this.heading(world, o) };
  }

  /** World points → canonical frame (n points). `out` may be `world`. */
  toCanonical(world: ArrayLike<number>, tf: CanonicalTransform, out: Float64Array, n = world.length / 3): Float64Array {
    const c = Math.cos(tf.yaw), s = -Math.sin(tf.yaw);
    for (let i = 0; i < n; i++) {
      const x = world[3 * i] - tf.x, y = world[3 * i + 1], z = world[3 * i + 2] - tf.z;
      out[3 * i] = c * x + s * z;
      out[3 * i + 1] = y;
      out[3 * i + 2] = -s * x + c * z;
    }
    return out;
  }

  /** Canonical points → world (n points). `out` may be `canon`. */
  toWorld(canon: ArrayLike<number>, tf: CanonicalTransform, out: Float64Array, n = canon.length / 3): Float64Array {
    const c = Math.cos(tf.yaw), s = Math.sin(tf.yaw);
    for (let i = 0; i < n; i++) {
      const x = canon[3 * i], y = canon[3 * i + 1], z = canon[3 * i + 2];
      out[3 * i] = c * x + s * z + tf.x;
      out[3 * i + 1] = y;
      out[3 * i + 2] = -s * x + c * z + tf.z;
    }
    return out;
  }

  /** World poses of one contiguous sequence (frames × 2 × J × 3) → features (frames × D), unnormalised. */
  encode(world: ArrayLike<number>, frames: number, tf: CanonicalTransform, out = new Float32Array(frames * this.dim)): Float32Array {
    const J = this.nJoints, D = this.dim, F3 = this.frameSize;
    const canon = this.toCanonical(world, tf, new Float64Array(frames * F3), frames * 2 * J);
    const yaw = new Float64Array(frames * 2);
    for (let t = 0; t < frames; t++) for (let p = 0; p < 2; p++) yaw[2 * t + p] = this.heading(canon, t * F3 + p * J * 3);
    for (let t = 0; t < frames; t++) {
      const f = t * D;
      for (let p = 0; p < 2; p++) {
        const s = this.slots[p], o = t * F3 + p * J * 3, prev = o - F3;
        for (let a = 0; a < 3; a++) {
          out[f + s.root + a] = canon[o + a];
          out[f + s.root_vel + a] = t === 0 ? 0 : canon[o + a] - canon[prev + a];
        }
        for (let j = 1; j < J; j++)
          for (let a = 0; a < 3; a++) {
            const k = 3 * (j - 1) + a;
            const local = canon[o + 3 * j + a] - canon[o + a];
            out[f + s.local + k] = local;
            out[f + s.local_vel + k] = t === 0 ? 0 : local - (canon[prev + 3 * j + a] - canon[prev + a]);
          }
        // heading change wrapped to [-π, π), as torch.remainder(d + π, 2π) − π
        const d = t === 0 ? 0 : yaw[2 * t + p] - yaw[2 * (t - 1) + p];
        const w = d + Math.PI;
        out[f + s.yaw_rate] = w - 2 * Math.PI * Math.floor(w / (2 * Math.PI)) - Math.PI;
      }
      const K = this.fieldJoints.length, f0 = this.sidecar.layout.field[0];
      const ao = t * F3 + this.actor * J * 3, ro = t * F3 + this.reactor * J * 3;
      for (let i = 0; i < K; i++)
        for (let j = 0; j < K; j++) {
          const ai = ao + 3 * this.fieldJoints[i], rj = ro + 3 * this.fieldJoints[j];
          const d = Math.hypot(canon[ai] - canon[rj], canon[ai + 1] - canon[rj + 1], canon[ai + 2] - canon[rj + 2]);
          out[f + f0 + i * K + j] = d < this.sidecar.field.threshold ? 1 : 0;
        }
    }
    return out;
  }

  /**
   * Moves the reactor's planned frames (frames × 2 × J × 3, in place) over the floor so that the first
   * continues the history (frames × 2 × J × 3): at the last history frame plus that frame's step. The
   * denoiser puts a plan's first root a centimetre or two off, more often towards the actor than away;
   * re-planned every S frames those offsets add up to a walk (in the page a still reactor crept towards
   * a still actor by 1.1 cm per plan). The plan's own motion from its first frame on is kept.
   * representation.py's anchor_reactor is the same rule.
   */
  anchorReactor(future: Float64Array, history: ArrayLike<number>, historyFrames: number): void {
    const f = this.frameSize, r = this.reactor * this.nJoints * 3;
    const last = (historyFrames - 1) * f + r, prev = last - f;
    const dx = 2 * history[last] - history[prev] - future[r], dz = 2 * history[last + 2] - history[prev + 2] - future[r + 2];
    for (let o = r; o < future.length; o += f)
      for (let j = 0; j < 3 * this.nJoints; j += 3) {
        future[o + j] += dx;
        future[o + j + 2] += dz;
      }
  }

  /** Features (frames × D), unnormalised → world poses (frames × 2 × J × 3), from root + local alone. */
  recover(feats: ArrayLike<number>, frames: number, tf: CanonicalTransform, out = new Float64Array(frames * this.frameSize)): Float64Array {
    const J = this.nJoints, D = this.dim;
    for (let t = 0; t < frames; t++)
      for (let p = 0; p < 2; p++) {
        const s = this.slots[p], f = t * D, o = t * this.frameSize + p * J * 3;
        for (let a = 0; a < 3; a++) out[o + a] = feats[f + s.root + a];
        for (let j = 1; j < J; j++) for (let a = 0; a < 3; a++) out[o + 3 * j + a] = feats[f + s.local + 3 * (j - 1) + a] + feats[f + s.root + a];
      }
    return this.toWorld(out, tf, out, frames * 2 * J);
  }

  /** In place: (x − mean) / std per feature. */
  normalise(x: Float32Array): Float32Array {
    const { mean, std } = this.sidecar, D = this.dim;
    for (let i = 0; i < x.length; i++) x[i] = (x[i] - mean[i % D]) / std[i % D];
    return x;
  }

  /** In place: z · std + mean per feature. */
  denormalise(z: Float32Array): Float32Array {
    const { mean, std } = this.sidecar, D = this.dim;
    for (let i = 0; i < z.length; i++) z[i] = z[i] * std[i % D] + mean[i % D];
    return z;
  }
}
