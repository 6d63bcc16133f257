// Gliding plans, given steps (src/planner/footsteps.ts), walked by the PD + assist body in MuJoCo WASM.
// The shipped planner slides the reactor's feet while its pelvis walks; the physics cannot, and the body
// ended on its toes. Each case re-plans every 10 frames from the stepped history, as the page does.
import { describe, expect, test } from 'vitest';
import { forwardKinematics } from '../../src/core/fk';
import { POSE, referenceFrameSize, stateLayout } from '../../src/core/protocol';
import { FootSteps } from '../../src/planner/footsteps';
import { PoseIk } from '../../src/planner/ik';
import { newSimulation, skeleton as s } from './mujoco';

const J3 = 3 * s.nJoints, fps = s.fps, H = 20, F = 40, STRIDE = 10;
const HEAD = s.jointNames.indexOf('head');
const L = stateLayout(s.nBodies, s.nJoints, s.nHinges);

/** The default pose at ground (x, z) turned by yaw: its feet go wherever the pelvis goes (a glide). */
function glide(x: number, z: number, yaw: number, out: Float64Array, o: number): void {
  const p = new Float64Array(J3);
  forwardKinematics(s, [x, s.rest[1] - 0.01, z], [Math.cos(yaw / 2), 0, Math.sin(yaw / 2), 0], s.defaultPose, p);
  out.set(p, o);
}

/** ground offset (x, z) and yaw after t s; each path moves for 1.5 s, then stands */
const PATHS: [string, (t: number) => [number, number, number]][] = [
  ['forward 0.7 m/s', (t) => [0, 0.7 * t, 0]],
  ['forward 1.2 m/s', (t) => [0, 1.2 * t, 0]],
  ['sideways 0.8 m/s', (t) => [0.8 * t, 0, 0]],
  ['diagonally 0.7 m/s', (t) => [0.5 * t, 0.5 * t, 0]],
  ['backward 0.4 m/s', (t) => [0, -0.4 * t, 0]],
  ['turning 90° in 1 s', (t) => [0, 0, (Math.min(1, t) * Math.PI) / 2]],
];

async function walk(path: (t: number) => [number, number, number], steps: boolean) {
  const at = (frame: number) => path(Math.min(1.5, Math.max(0, frame / fps)));
  const sim = await newSimulation();
  const st = new Float64Array(L.length);
  sim.writeState(st, L, false);
  const actor = st.slice(L.actorBodies, L.actorBodies + s.nBodies * POSE);
  for (let b = 0; b < s.nBodies; b++) actor[POSE * b] += 20; // out of the way
  sim.setActor(actor);
  const p0 = sim.reactorBodyPosition(0), size = referenceFrameSize(s.nHinges);
  const history = new Float64Array(H * J3);
  for (let i = 0; i < H; i++) glide(p0[0], p0[2], 0, history, i * J3);
  const limbs = { twoBoneLimbs: true }, footsteps = new FootSteps(s, limbs), ik = new PoseIk(s, limbs); // as the planner engine's
  let minHead = Infinity;
  for (let t0 = 0; t0 < 4 * fps; t0 += STRIDE) {
    const plan = new Float64Array(F * J3), ref = new Float64Array(F * size);
    for (let f = 0; f < F; f++) {
      const [x, z, yaw] = at(t0 + f + 1);
      glide(p0[0] + x, p0[2] + z, yaw, plan, f * J3);
    }
    // as the planner worker does: the steps in the plan (the next history), the bob in the IK's copy only
    const stepped = steps && footsteps.apply(plan, F, history, H, J3, 0), pose = plan.slice();
    if (stepped) footsteps.bobDown(pose, F, J3, 0);
    for (let f = 0; f < F; f++) ik.solve(pose, f * J3, ref, f * size);
    sim.setReference(ref, sim.simTime + sim.controlDt, true);
    for (let k = 0; k < STRIDE; k++) {
      expect(sim.step().reset).toBeUndefined();
      minHead = Math.min(minHead, sim.reactorBodyPosition(HEAD)[1]);
    }
    history.copyWithin(0, STRIDE * J3);
    history.set(plan.subarray(0, STRIDE * J3), (H - STRIDE) * J3);
  }
  const end = sim.reactorBodyPosition(0), [x, z] = at(Infinity);
  sim.delete();
  return { head: minHead / s.rest[3 * HEAD + 1], off: Math.hypot(end[0] - p0[0] - x, end[2] - p0[2] - z) };
}

describe('gliding plans with steps under them: the PD + assist body walks them on its feet', () => {
  for (const [name, path] of PATHS)
    test(name, async () => {
      const r = await walk(path, true);
      console.log(`${name}: lowest head ${r.head.toFixed(2)} × standing, ends ${r.off.toFixed(3)} m from the path's end`);
      expect(r.head).toBeGreaterThan(0.9);
      expect(r.off).toBeLessThan(0.1);
    });

  test('without the steps the fast glide is not walked on its feet (the case above is not trivial)', async () => {
    const r = await walk(PATHS[1][1], false);
    console.log(`forward 1.2 m/s, gliding: lowest head ${r.head.toFixed(2)} × standing`);
    expect(r.head).toBeLessThan(0.9);
  });
});
