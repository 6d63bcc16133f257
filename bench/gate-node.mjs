#!/usr/bin/env node
// The policy's quality gate (tests/e2e/policy.test.mjs: a minute of puppeting, tests/e2e/puppet-script.mjs) in Node,
// on the page's own modules and without the browser's clock: the puppet (src/actor/puppet.ts) plays the script at the
// control rate, the real PlannerClient asks an in-process PlannerEngine (workers/planner/engine.ts: DDIM, footsteps,
// IK) for plans, each answered a fixed number of control steps after it was asked (--latency), and the shipped policy
// tracks the plans in MuJoCo WASM with no assist, as the physics worker runs it. A run is deterministic given its
// seed (the planner's noise); runs differ only in it. Where a Chromium gate run takes a minute of wall time and differs
// from the next by ±2–3 stand-ups for timing reasons no one controls, this runs a minute in ~10 s, and a change is
// compared over the same seeds.
//   node bench/gate-node.mjs [--runs 10] [--seconds 60] [--latency 1] [--seed 0] [--policy DIR] [--planner DIR]
//                            [--idle] [--no-planner] [--no-actor-collisions] [--deadband M] [--free-bones] [--trace FILE.json]
//                            [--xml FILE] [--steps N] [--frame-shifts]
// --idle: the actor stands where it starts; --no-planner: no plans (the reactor tracks its idle pose); --deadband: the
// planner client's historyDeadband (src/planner/history.ts) instead of its default; --free-bones: the history's plan
// frames keep the plan's own bone lengths (historyBoneLengths off, as before session 39); --trace: per
// control step the pelvis, head, ankles, toes and hips (the heading) of the body, the actor and the followed plan, and which of the
// reactor's geoms touch which of the actor's, how deep, into FILE-<seed>.json;
// --planner: planner.onnx and planner.json from DIR instead of the shipped ones;
// --xml: another humanoid.xml for the simulation (a physics variant; the planner's skeleton stays the shipped one);
// --steps: the plans' DDIM steps instead of the sidecar's (humanx calm / answers --steps offline);
// --frame-shifts: each history frame keeps its own shift to the body (historyOneShift off, history.ts alignHistory).
// Prints one line per run (stand-ups, when) and one JSON summary.
import { readFileSync, writeFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { ROOT, importCore } from './bundle.mjs';
import { SCRIPT } from '../tests/e2e/puppet-script.mjs';
import { r } from './stats.mjs';

const args = process.argv.slice(2);
const opt = (name, d) => (args.includes(name) ? args[args.indexOf(name) + 1] : d);
// latency 1: the page's plans in Chromium on the 2-core machine were followed 1 control step after their history
// ended (planner.ageAtUse: median and 90th percentile 0.033 s, at most 0.2 s, over a gate minute; session 34)
const RUNS = Number(opt('--runs', 10)), SECONDS = Number(opt('--seconds', 60)), LATENCY = Number(opt('--latency', 1));
const SEED = Number(opt('--seed', 0)), POLICY_DIR = opt('--policy', 'public/models');
const STEPS = args.includes('--idle') ? [] : SCRIPT;
const DEADBAND = opt('--deadband', null) === null ? null : Number(opt('--deadband', 0));
const NO_CONTACT = args.includes('--no-actor-collisions'), TRACE = opt('--trace', null);
/** s of sim time before the script starts: the planner's history fills and the first plans come, as before the gate */
const WARMUP_S = 2;

const core = await importCore(`
export { Simulation } from './workers/physics/simulation.ts';
export { Policy, buildObservation, parsePolicySpec } from './workers/physics/policy.ts';
export { PlannerEngine } from './workers/planner/engine.ts';
export { PlannerClient } from './src/planner/client.ts';
export { parseSidecarText, ddimTimesteps } from './src/planner/sidecar.ts';
export { parseSkeletonText } from './src/core/skeleton.ts';
export { layoutForSkeleton, createState, decodeScalars, DEFAULT_SETTINGS, POSE } from './src/core/protocol.ts';
export { Puppet } from './src/actor/puppet.ts';
export { restPose, jointPositions, bodyPoses } from './src/actor/pose.ts';
`, 'gate-node');
const mj = await (await import('mujoco')).default();
const file = (f) => readFileSync(resolve(ROOT, f));
const xmlFile = opt('--xml', 'public/models/humanoid.xml'), xml = file(xmlFile).toString();
const skel = core.parseSkeletonText(file('public/models/skeleton.json').toString(), 'public/models/skeleton.json');
const PLANNER_DIR = opt('--planner', 'public/models');
const plannerFile = `${PLANNER_DIR}/planner.onnx`, model = new Uint8Array(file(plannerFile));
const sidecar = core.parseSidecarText(file(`${PLANNER_DIR}/planner.json`).toString(), `${PLANNER_DIR}/planner.json`);
if (opt('--steps', null) !== null) {
  sidecar.steps = Number(opt('--steps', 0));
  try {
    core.ddimTimesteps(sidecar.T, sidecar.steps); // the sampler's own check of the range
  } catch (e) {
    console.error(`--steps: ${e.message}`);
    process.exit(2);
  }
}
const layout = core.layoutForSkeleton(skel);
const TRACED = ['pelvis', 'head', 'left_ankle', 'right_ankle', 'left_foot', 'right_foot', 'left_hip', 'right_hip'], TRACED_AT = TRACED.map((n) => skel.jointNames.indexOf(n));
const HEAD = skel.jointNames.indexOf('head'), PEOPLE = Object.keys(sidecar.people).length;
const ANKLES = ['left_ankle', 'right_ankle'].map((n) => skel.jointNames.indexOf(n)), STAND = skel.rest[3 * ANKLES[0] + 1], ON_AIR_M = 0.015;

const spec = (() => {
  const sim = core.Simulation.load(mj, xml, xmlFile, skel);
  const s = core.parsePolicySpec(JSON.parse(file(`${POLICY_DIR}/policy.json`)), `${POLICY_DIR}/policy.json`, skel, sim.actuators(), skel.fps);
  sim.delete();
  return s;
})();
const policy = await core.Policy.load(new Uint8Array(file(`${POLICY_DIR}/policy.onnx`)), `${POLICY_DIR}/policy.onnx`, spec);

/**
 * A planner worker in this thread: a plan asked for is made at once and answered LATENCY control steps later, so the
 * timing, and with it the run, repeats exactly.
 */
class InlineWorker {
  listeners = [];
  due = [];
  constructor(engine, seedOffset) {
    this.engine = engine;
    this.seedOffset = seedOffset;
  }
  addEventListener(type, fn) {
    if (type === 'message') this.listeners.push(fn);
  }
  postMessage(m) {
    if (m.type === 'init') this.due.push({ at: -1, reply: Promise.resolve({ type: 'ready', backend: 'wasm', threads: 1, callMs: 0 }) });
    else if (m.type === 'plan') {
      const reply = this.engine.plan({ history: m.history, text: m.text, steps: m.steps, seed: m.seed + this.seedOffset })
        .then((p) => ({ type: 'plan', id: m.id, future: p.future, reference: p.reference, steps: p.steps, ms: p.ms }));
      this.due.push({ at: this.step + LATENCY, reply });
    }
  }
  terminate() {}
  /** Delivers the answers due by control step `step`. */
  async deliver(step) {
    this.step = step;
    const now = this.due.filter((d) => d.at <= step);
    this.due = this.due.filter((d) => d.at > step);
    for (const d of now) {
      const data = await d.reply;
      for (const fn of this.listeners) fn({ data });
    }
  }
}

async function run(i) {
  // an engine per run: its IK carries its last solution from plan to plan, and a run must not start from another's
  const engine = await core.PlannerEngine.create({ model, modelFile: plannerFile, sidecar, skeleton: skel, threads: 1 });
  const sim = core.Simulation.load(mj, xml, xmlFile, skel);
  sim.setSettings({ ...core.DEFAULT_SETTINGS, tracker: 'policy' });
  sim.attachPolicy(spec);
  if (NO_CONTACT) sim.disableActorCollisions();
  const obs = new Float32Array(spec.obsSize), state = core.createState(layout);
  const publish = () => {
    sim.writeState(state.raw, layout, false);
    core.decodeScalars(layout, state);
    state.seq = sim.controlStep;
  };
  publish();
  // the actor starts where the model file puts it, as in the page (src/main.ts)
  const a0 = state.actorBodies, qw = a0[3], qx = a0[4], qy = a0[5], qz = a0[6];
  const fx = 2 * (qx * qz + qw * qy), fz = 1 - 2 * (qx * qx + qy * qy); // the body's z axis, turned
  const puppet = new core.Puppet(skel, { x: a0[0], z: a0[2], heading: Math.atan2(fx, fz) });
  const pose = core.restPose(skel), actorJoints = new Float64Array(skel.nJoints * 3), actorBodies = new Float64Array(skel.nBodies * core.POSE);
  const worker = new InlineWorker(engine, 100_000 * (SEED + i));
  const physics = {
    pushReference: (frames, o) => (o.resets === undefined || o.resets >= sim.resetCount) && sim.setReference(frames, o.t0, o.replace ?? true),
    pushActorPlan: (joints, t0) => sim.setActorPlan(joints, t0),
    clearReference: () => sim.setReference(new Float64Array(0), undefined, true),
    read: () => state,
  };
  const client = new core.PlannerClient({
    model: new ArrayBuffer(0), modelFile: plannerFile, sidecar, skeleton: skel, physics, standby: false,
    createWorker: () => worker,
    settings: {
      planTimeoutMs: 1e9, silenceTimeoutMs: 1e9, enabled: !args.includes('--no-planner'), historyBoneLengths: !args.includes('--free-bones'), historyOneShift: !args.includes('--frame-shifts'),
      ...(DEADBAND !== null ? { historyDeadband: DEADBAND } : {}),
    },
  });
  const h = {
    walkTo: (x, z) => puppet.walkTo(x, z),
    playGesture: (g) => puppet.playGesture(g),
    setHandTarget: (side, p) => puppet.setHand(side, p),
    state: () => ({ reactor: { joints: [[state.reactorJoints[0], state.reactorJoints[1], state.reactorJoints[2]]] } }),
  };
  const standUps = [], trace = [];
  let onAir = 0;
  const jointsAt = (a, js) => js.flatMap((j) => [a[3 * j], a[3 * j + 1], a[3 * j + 2]].map((v) => r(v, 3)));
  const plannedAt = (t) => {
    const p = client.plan;
    const f = p && Math.round((t - p.histEnd) * skel.fps) - 1, J3 = 3 * skel.nJoints, at = (f * PEOPLE + sidecar.people.reactor) * J3;
    if (!p || f < 0 || f >= sidecar.future) return null;
    return p.future.subarray(at, at + J3);
  };
  let next = 0, minHead = Infinity;
  const steps = Math.round((WARMUP_S + SECONDS) / sim.controlDt);
  for (let k = 0; k < steps; k++) {
    const t = sim.simTime - WARMUP_S;
    while (next < STEPS.length && t >= STEPS[next][0]) STEPS[next++][1](h);
    puppet.update(sim.controlDt, pose);
    core.jointPositions(skel, pose, actorJoints);
    core.bodyPoses(skel, pose, actorJoints, actorBodies);
    sim.setActor(actorBodies);
    const reset = sim.beginStep();
    if (reset && t >= 0) standUps.push(r(t, 1));
    const inputs = sim.policyInputs();
    core.buildObservation(spec, inputs, obs);
    sim.finishStep(await policy.act(obs), reset);
    publish();
    if (t >= 0) minHead = Math.min(minHead, state.reactorJoints[3 * HEAD + 1]);
    // the observed reference one step ahead with both ankles over the floor (MuJoCo z): a body told to stand on air
    if (t >= 0 && ANKLES.every((j) => inputs.refFuture[3 * j + 2] - STAND > ON_AIR_M)) onAir++;
    if (TRACE && t >= 0) {
      const plan = plannedAt(sim.simTime);
      // pelvis, head, ankles, toes and hips of the body, the actor and the followed plan
      trace.push({ t: r(t, 3), reset: !!reset, plan: client.plan?.id ?? null, body: jointsAt(state.reactorJoints, TRACED_AT), actor: jointsAt(state.actorJoints, TRACED_AT),
        planned: plan ? jointsAt(plan, TRACED_AT) : null, contacts: state.contactsReactorActor, touching: sim.reactorActorContacts(),
        // MuJoCo frame (Z-up): the body and its observed reference one control step ahead, as the policy sees them
        mj_body: jointsAt(inputs.pos, TRACED_AT), mj_ref: jointsAt(inputs.refFuture, TRACED_AT) });
    }
    await worker.deliver(sim.controlStep);
    client.update(state);
  }
  const plans = client.plansMade;
  client.dispose();
  await Promise.all(worker.due.map((d) => d.reply)); // a plan still out must not outlive the run's engine
  engine.dispose();
  sim.delete();
  if (TRACE) writeFileSync(TRACE.replace('.json', `-${SEED + i}.json`), JSON.stringify({ joints: TRACED, trace }));
  return { standUps, minHead: r(minHead, 2), plans, onAir };
}

const all = [], onAir = [];
const t0 = performance.now();
for (let i = 0; i < RUNS; i++) {
  const res = await run(i);
  all.push(res.standUps.length);
  onAir.push(res.onAir);
  console.error(`run ${i} (seed ${SEED + i}): ${res.standUps.length} stand-ups${res.standUps.length ? ` at ${res.standUps.join(', ')} s` : ''}; `
    + `lowest head ${res.minHead} m, ${res.plans} plans, ${res.onAir} control steps with the reference's feet both over ${ON_AIR_M} m up`);
}
await policy.release();
const mean = all.reduce((a, b) => a + b, 0) / all.length;
const sd = Math.sqrt(all.reduce((a, b) => a + (b - mean) ** 2, 0) / Math.max(1, all.length - 1));
console.log(JSON.stringify({
  runs: RUNS, seconds: SECONDS, latency_steps: LATENCY, seed: SEED, policy: POLICY_DIR, planner: PLANNER_DIR, ddim_steps: sidecar.steps,
  stand_ups: all, mean: r(mean, 2), sd: r(sd, 2), runs_without: all.filter((n) => n === 0).length,
  reference_on_air_steps: onAir.reduce((a, b) => a + b, 0),
  wall_s: r((performance.now() - t0) / 1000, 0),
}));
