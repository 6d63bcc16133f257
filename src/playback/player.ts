/**
 * Plays an actor clip as the actor source. Joint positions become the actor's
 * pose (pelvis + world joint rotations) through the planner's IK, unclipped:
 * the actor is mocap, not bound by the reactor's limits. The clip is moved so
 * that its own reactor's first frame stands where the page's reactor stands
 * (clips without one: the actor starts `distance` m in front of the reactor,
 * facing it), so a handshake in the clip meets the reactor's hand.
 */

import * as THREE from 'three';
import type { Skeleton } from '../core/skeleton';
import type { ActorPose } from '../actor/pose';
import type { ActorSource } from '../actor/source';
import { matToQuat, PoseIk } from '../planner/ik';
import type { ActorClip } from './clip';

/** Ground point and heading (0 faces +Z) of a pose's pelvis and hips/shoulders (same rule as the planner's canonical frame). */
export function groundFrame(skel: Skeleton, pos: ArrayLike<number>, o: number): { x: number; z: number; yaw: number } {
  const j = (n: string) => o + 3 * skel.jointNames.indexOf(n);
  const [lh, rh, ls, rs] = [j('left_hip'), j('right_hip'), j('left_shoulder'), j('right_shoulder')];
  const ax = pos[lh] - pos[rh] + pos[ls] - pos[rs], az = pos[lh + 2] - pos[rh + 2] + pos[ls + 2] - pos[rs + 2];
  return { x: pos[o], z: pos[o + 2], yaw: Math.atan2(-az, ax) };
}

export class ClipPlayer implements ActorSource {
  readonly kind = 'clip' as const;
  time = 0;
  private last: number | null = null;
  private readonly root: Float64Array;
  private readonly quats: THREE.Quaternion[][];
  private readonly qa = new THREE.Quaternion();

  /**
   * reactor: the page reactor's joint positions now (nJoints × 3), where the clip is placed; clock: the
   * seconds the clip plays on (the page gives the physics' simulated time).
   */
  constructor(readonly clip: ActorClip, skel: Skeleton, reactor: ArrayLike<number>, private readonly clock: () => number,
    readonly loop = false, distance = 1.0) {
    const J = skel.nJoints, n = clip.frames;
    const now = groundFrame(skel, reactor, 0);
    let from: { x: number; z: number; yaw: number }, to: { x: number; z: number; yaw: number };
    if (clip.reactor) {
      from = groundFrame(skel, clip.reactor, 0);
      to = now;
    } else {
      // actor-only: its first frame goes `distance` in front of the reactor, turned to face it
      from = groundFrame(skel, clip.actor, 0);
      to = { x: now.x + distance * Math.sin(now.yaw), z: now.z + distance * Math.cos(now.yaw), yaw: now.yaw + Math.PI };
    }
    const dy = to.yaw - from.yaw, c = Math.cos(dy), s = Math.sin(dy);
    const placed = new Float64Array(clip.actor.length);
    for (let i = 0; i < n * J; i++) {
      const x = clip.actor[3 * i] - from.x, z = clip.actor[3 * i + 2] - from.z;
      placed[3 * i] = c * x + s * z + to.x;
      placed[3 * i + 1] = clip.actor[3 * i + 1];
      placed[3 * i + 2] = -s * x + c * z + to.z;
    }
    const ik = new PoseIk(skel, { clip: false });
    const ref = new Float64Array(7 + skel.nHinges), rot = new Float64Array(9 * J), q = new Float64Array(4);
    this.root = new Float64Array(n * 3);
    this.quats = [];
    for (let t = 0; t < n; t++) {
      ik.solve(placed, t * J * 3, ref, 0, rot);
      this.root.set(placed.subarray(t * J * 3, t * J * 3 + 3), 3 * t);
      this.quats.push(Array.from({ length: J }, (_, j) => {
        matToQuat(rot.subarray(9 * j, 9 * j + 9), q, 0);
        return new THREE.Quaternion(q[1], q[2], q[3], q[0]);
      }));
    }
  }

  get duration(): number {
    return (this.clip.frames - 1) / this.clip.fps;
  }

  get done(): boolean {
    return !this.loop && this.time >= this.duration;
  }

  /**
   * Advances by the clock, not by `dt`: the page caps dt for the puppet's gait, which on a slow
   * frame rate would play the clip slower than the physics runs; and the wall clock (used before)
   * played it 4× too fast for the reactor in a page slowed to 0.25× (?timescale).
   */
  update(_dt: number, pose: ActorPose): void {
    const now = this.clock();
    this.time += this.last === null ? 0 : Math.max(0, now - this.last);
    this.last = now;
    if (this.loop) this.time %= this.duration;
    const u = Math.min(this.time, this.duration) * this.clip.fps;
    const i = Math.min(this.clip.frames - 2, Math.floor(u)), w = u - i;
    pose.root.set(
      this.root[3 * i] + w * (this.root[3 * i + 3] - this.root[3 * i]),
      this.root[3 * i + 1] + w * (this.root[3 * i + 4] - this.root[3 * i + 1]),
      this.root[3 * i + 2] + w * (this.root[3 * i + 5] - this.root[3 * i + 2]),
    );
    const a = this.quats[i], b = this.quats[i + 1];
    for (let j = 0; j < a.length; j++) pose.rot[j].copy(this.qa.copy(a[j]).slerp(b[j], w));
  }
}
