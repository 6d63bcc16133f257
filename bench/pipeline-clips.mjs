#!/usr/bin/env node
// The page's reference pipeline on the test clips, tracked by the shipped policy (no assist) in MuJoCo WASM.
// Each clip's reactor, on the sim body, stands in for a perfect plan: every 10 frames the next 40 go through what the
// planner worker does to a plan (workers/planner/engine.ts: FootSteps ground / apply / bobDown / groundFeet, then
// PoseIk) and become the reference, as in the page; the actor's joints are the clip's. The actor collides with nothing,
// as in training's evaluation (--actor-collisions: it does, as in the page, its limbs' geoms oriented as at rest).
// Deterministic, and ~40 s a pass where a gate run takes a minute and differs from the next by ±2–3 stand-ups.
//   python scripts/make-pipeline-clips.py          # once: data/pipeline-clips.json from data/procedural/test.npz
//   node bench/pipeline-clips.mjs [--only handshake,walk_at] [--every 2] [--actor-collisions]
// Prints one JSON object: per way of making the reference, the clips failed (a fall, or the mean joint error to the
// clip above 0.5 m in some frame: the paper's criterion), the falls, and the mean joint error to the clip (mm):
//   page          the page's pipeline (footsteps where the pelvis walks, two-bone limbs)
//   bone_by_bone  the same with PoseIk's bone-by-bone limbs (as the page had them before session 33)
//   plan_legs     no footsteps: the plan's own legs (a planner that steps as the data does)
//   angles        the clips' own angles, no IK (what training's references are)
import { existsSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { ROOT, importCore } from './bundle.mjs';
import { r } from './stats.mjs';

const args = process.argv.slice(2);
const opt = (name, d) => (args.includes(name) ? args[args.indexOf(name) + 1] : d);
const CLIPS = join(ROOT, 'data/pipeline-clips.json');
if (!existsSync(CLIPS)) {
  console.error(`${CLIPS} is missing: run python scripts/make-pipeline-clips.py first`);
  process.exit(1);
}
const core = await importCore(`
export { Simulation } from './workers/physics/simulation.ts';
export { Policy, buildObservation, parsePolicySpec } from './workers/physics/policy.ts';
export { parseSkeletonText } from './src/core/skeleton.ts';
export { stateLayout, referenceFrameSize, POSE } from './src/core/protocol.ts';
export { fromMujoco, quatFromMujoco } from './src/core/axes.ts';
export { FootSteps } from './src/planner/footsteps.ts';
export { PoseIk } from './src/planner/ik.ts';
`, 'pipeline-clips');
const mj = await (await import('mujoco')).default();
const models = join(ROOT, 'public/models');
const xmlFile = 'public/models/humanoid.xml', xml = readFileSync(join(ROOT, xmlFile), 'utf8');
const skel = core.parseSkeletonText(readFileSync(join(models, 'skeleton.json'), 'utf8'), 'public/models/skeleton.json');
const sidecar = JSON.parse(readFileSync(join(models, 'policy.json'), 'utf8'));
const onnx = new Uint8Array(readFileSync(join(models, 'policy.onnx')));
const L = core.stateLayout(skel.nBodies, skel.nJoints, skel.nHinges);
const J = skel.nJoints, J3 = 3 * J, H = 20, F = 40, STRIDE = 10, LOST_M = 0.5;
const only = opt('--only', null)?.split(','), every = Number(opt('--every', 1)), ACTOR_COLLISIONS = args.includes('--actor-collisions');
const clips = JSON.parse(readFileSync(CLIPS, 'utf8')).clips.filter((c, i) => (!only || only.includes(c.kind)) && i % every === 0);

const spec = (() => {
  const sim = core.Simulation.load(mj, xml, xmlFile, skel);
  const s = core.parsePolicySpec(sidecar, 'policy.json', skel, sim.actuators(), skel.fps);
  sim.delete();
  return s;
})();
const policy = await core.Policy.load(onnx, 'policy.onnx', spec);

/** One clip tracked from its first state; `mode` says how its frames become the reference. */
async function track(clip, mode) {
  const sim = core.Simulation.load(mj, xml, xmlFile, skel);
  sim.attachPolicy(spec);
  if (!ACTOR_COLLISIONS && sim.disableActorCollisions() === 0) throw new Error('no actor geoms to take out of collisions');
  const st = new Float64Array(L.length);
  sim.writeState(st, L, false);
  const actor = st.slice(L.actorBodies, L.actorBodies + skel.nBodies * core.POSE);
  sim.loadMujocoState(clip.qpos[0], clip.qvel0);
  const T = clip.reactor.length, at = (t) => Math.min(T - 1, Math.max(0, t));
  const limbs = { twoBoneLimbs: mode !== 'bone_by_bone' }, footsteps = new core.FootSteps(skel, limbs), ik = new core.PoseIk(skel, limbs);
  const size = core.referenceFrameSize(skel.nHinges), hinge = sim.hingeQposAddresses(), obs = new Float32Array(spec.obsSize);
  const history = new Float64Array(H * J3);
  for (let i = 0; i < H; i++) history.set(clip.reactor[at(i - H + 1)], i * J3);
  let falls = 0, lost = false, err = 0, n = 0;
  for (let t0 = 0; t0 < T - 1; t0 += STRIDE) {
    const plan = new Float64Array(F * J3), ref = new Float64Array(F * size);
    for (let f = 0; f < F; f++) plan.set(clip.reactor[at(t0 + f + 1)], f * J3);
    if (mode === 'angles') {
      for (let f = 0; f < F; f++) {
        const q = clip.qpos[at(t0 + f + 1)];
        core.fromMujoco(q, 0, ref, f * size);
        core.quatFromMujoco(q, 3, ref, f * size + 3);
        hinge.forEach((a, i) => (ref[f * size + 7 + i] = q[a]));
      }
    } else {
      if (mode === 'plan_legs') footsteps.ground(plan, F, J3, 0);
      const pose = mode === 'plan_legs' ? plan : footsteps.prepare(plan, F, history, H, J3, 0);
      for (let f = 0; f < F; f++) ik.solve(pose, f * J3, ref, f * size);
    }
    sim.setReference(ref, sim.simTime + sim.controlDt, true);
    const yhat = new Float64Array(F * J3);
    for (let f = 0; f < F; f++) yhat.set(clip.actor[at(t0 + f + 1)], f * J3);
    sim.setActorPlan(yhat, sim.simTime + sim.controlDt);
    for (let k = 0; k < STRIDE && t0 + k < T - 1; k++) {
      const a = clip.actor[at(t0 + k + 1)];
      for (let b = 0; b < skel.nBodies; b++) for (let q = 0; q < 3; q++) actor[core.POSE * b + q] = a[3 * skel.bodyJoint[b] + q]; // a hand on its wrist
      sim.setActor(actor);
      const reset = sim.beginStep();
      if (reset) falls++;
      core.buildObservation(spec, sim.policyInputs(), obs);
      sim.finishStep(await policy.act(obs), reset);
      const g = clip.reactor[at(t0 + k + 1)];
      let d = 0;
      for (let j = 0; j < J; j++) {
        const p = sim.reactorBodyPosition(j);
        d += Math.hypot(p[0] - g[3 * j], p[1] - g[3 * j + 1], p[2] - g[3 * j + 2]);
      }
      lost ||= d / J > LOST_M;
      err += d / J;
      n++;
    }
    // the next history: the clip's frames (a perfect planner's plans continue its history; were it this plan's
    // stepped legs, as in the page, the clip's next frames would jump off them)
    for (let i = 0; i < H; i++) history.set(clip.reactor[at(t0 + STRIDE - H + 1 + i)], i * J3);
  }
  sim.delete();
  return { failed: falls > 0 || lost, falls, err, n };
}

const out = { clips: clips.length, data: 'data/pipeline-clips.json', actor_collisions: ACTOR_COLLISIONS };
for (const mode of ['page', 'bone_by_bone', 'plan_legs', 'angles']) {
  let failed = 0, falls = 0, err = 0, n = 0;
  const perKind = {};
  for (const clip of clips) {
    const c = await track(clip, mode);
    failed += c.failed;
    falls += c.falls;
    err += c.err;
    n += c.n;
    perKind[clip.kind] = (perKind[clip.kind] ?? 0) + c.failed;
  }
  out[mode] = { failed, falls, mean_joint_error_mm: r((1000 * err) / n, 0), failed_per_kind: perKind };
  console.error(`${mode}: ${failed}/${clips.length} failed, ${falls} falls`);
}
await policy.release();
console.log(JSON.stringify(out, null, 1));
