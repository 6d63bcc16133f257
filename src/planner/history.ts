/**
 * What the planner is told the reactor did: its own plan, moved to where the simulated body is.
 *
 * Fed back as is, the simulated reactor ratchets. The PD + assist tracker lags and sags under its
 * reference by a few centimetres standing and by tens of centimetres walking; the planner continues
 * that sag as motion, the tracker sags under the new plan again, and within seconds a reactor has
 * sunk into a crouch (measured in the page: pelvis 0.95 → 0.46 m in 10 s with nothing to do, 0.93 →
 * 0.45 m in 1.5 s walking up for a handshake, the planner following the body down). The planner was
 * trained on its own roll-outs, so its own posture is what it knows how to continue. Where the body
 * IS matters, though: pushed, blocked by the actor or left behind, the planner must plan from there.
 *
 * So each history frame is the plan's pose, translated over the floor by α times the horizontal
 * offset of the simulated pelvis from the planned one; α rises from 0 to 1 as that offset grows from
 * `deadband` to 2·`deadband` (tracking error is ignored, a displacement is seen in full). deadband 0
 * is the paper's literal loop: the simulated body, posture and all. When a plan is asked for, every
 * plan-built frame is moved once more, to the latest frame's translation (alignHistory below), and keeps the
 * skeleton's bone lengths (keepBoneLengths below).
 */

/**
 * Rewrites one reactor frame in place: `sim` (J × 3 Y-up joints, pelvis first) becomes the history
 * frame for the planned frame `plan` (J × 3). Returns α, the share of the body's displacement kept.
 */
export function trustPlan(sim: Float32Array | Float64Array, plan: ArrayLike<number>, deadband: number): number {
  if (!(deadband > 0)) return 1;
  const dx = sim[0] - plan[0], dz = sim[2] - plan[2];
  const alpha = Math.min(1, Math.max(0, Math.hypot(dx, dz) / deadband - 1));
  for (let i = 0; i < sim.length; i += 3) {
    sim[i] = plan[i] + alpha * dx;
    sim[i + 1] = plan[i + 1];
    sim[i + 2] = plan[i + 2] + alpha * dz;
  }
  return alpha;
}

/**
 * Moves every reactor frame of a history (H frames of `frameSize` values, the reactor's J × 3 joints at
 * `reactorAt` in each) that was built from a plan by the shift of the last frame instead of its own:
 * `shifts` (H × 2) holds each frame's ground shift (x, z) off its plan, NaN for a frame that is the body
 * itself. Shifted frame by frame, a body creeping off a still plan reads as a walk in the history, the
 * planner continues it, the body follows the faster plan and the next history walks faster still (in a
 * page recording the reference went from standing to 1.6 m/s in 2 s and the body fell backwards away
 * from the actor, docs/policy/README.md, session 26). With one shift the history moves as the plan did,
 * from where the body is now.
 */
export function alignHistory(history: Float32Array, shifts: Float32Array, frameSize: number, reactorAt: number, joints: number): void {
  const H = shifts.length / 2, sx = shifts[2 * (H - 1)], sz = shifts[2 * (H - 1) + 1];
  if (!Number.isFinite(sx)) return;
  for (let h = 0; h < H; h++) {
    if (!Number.isFinite(shifts[2 * h])) continue;
    const dx = sx - shifts[2 * h], dz = sz - shifts[2 * h + 1], at = h * frameSize + reactorAt;
    for (let j = 0; j < joints; j++) {
      history[at + 3 * j] += dx;
      history[at + 3 * j + 2] += dz;
    }
  }
}

/**
 * In place: a reactor frame (J × 3, parents before children) with each bone set to its skeleton length along its
 * own direction, each joint carried by its parent's correction.
 *
 * The planner writes joint positions, not angles, so nothing holds its bones to a length, and fed its own posture
 * its legs grow: with the actor idle, in every seed of the Node gate, the plan's pelvis-to-right-ankle distance went
 * from 0.895 m to 0.94 m between 18 and 27 s, the pelvis rose with it and the other foot left the floor, and the body
 * told to stand on one leg fell (docs/policy/README.md, session 39). Only the history is mended: the plan itself is
 * what the IK (ik.ts) reads, and it takes the bones' directions alone.
 */
export function keepBoneLengths(frame: Float32Array | Float64Array, parents: Int32Array, offsets: Float64Array): void {
  const J = parents.length, orig = Float64Array.from(frame.subarray(0, 3 * J));
  for (let j = 1; j < J; j++) {
    const p = parents[j], len = Math.hypot(offsets[3 * j], offsets[3 * j + 1], offsets[3 * j + 2]);
    const dx = orig[3 * j] - orig[3 * p], dy = orig[3 * j + 1] - orig[3 * p + 1], dz = orig[3 * j + 2] - orig[3 * p + 2];
    const d = Math.hypot(dx, dy, dz), k = d > 1e-9 ? len / d : 1; // (a bone of no length has no direction: carried only)
    frame[3 * j] = frame[3 * p] + k * dx;
    frame[3 * j + 1] = frame[3 * p + 1] + k * dy;
    frame[3 * j + 2] = frame[3 * p + 2] + k * dz;
  }
}
