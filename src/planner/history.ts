/**
 * What the planner is told the reactor did: its own plan, unless the simulated body left it.
 *
 * Fed back as is, the simulated reactor ratchets: the tracker lags its reference by a few
 * centimetres (gravity, contacts), the planner continues that lag as motion, the tracker lags
 * the new plan again, and in ten seconds a reactor with nothing to do has walked half a metre
 * and sunk into a crouch (measured in the page: pelvis 0.95 → 0.46 m, every frame within
 * 4–14 cm of its plan). The planner was trained on its own roll-outs, so its own frames are
 * what it knows how to continue. A body that really departs — pushed, blocked by the actor,
 * fallen — must reach the planner, though, or it plans for a body that is not there.
 *
 * So each history frame is plan + α·(sim − plan), where α rises from 0 to 1 as the largest
 * joint distance between the two grows from `deadband` to 2·`deadband`: tracking error is
 * ignored, a departure is seen in full. deadband 0 is the paper's literal loop (always the
 * simulated state).
 */

/**
 * Blends one reactor frame in place: `sim` (J × 3, overwritten with the result) toward `plan`
 * (J × 3). Returns α, the weight the simulated state kept (1: all sim).
 */
export function trustPlan(sim: Float32Array | Float64Array, plan: ArrayLike<number>, deadband: number): number {
  if (!(deadband > 0)) return 1;
  let far = 0;
  for (let i = 0; i < sim.length; i += 3)
    far = Math.max(far, Math.hypot(sim[i] - plan[i], sim[i + 1] - plan[i + 1], sim[i + 2] - plan[i + 2]));
  const alpha = Math.min(1, Math.max(0, far / deadband - 1));
  for (let i = 0; i < sim.length; i++) sim[i] = plan[i] + alpha * (sim[i] - plan[i]);
  return alpha;
}
