#!/usr/bin/env node
// Physics worker benchmark in Node (real MuJoCo WASM): ms per control step
// (8 substeps at 240 Hz → one 30 Hz control step) and real-time factor, for the
// reactor standing idle and for the actor pushing into it; plus the time a
// crashed worker takes to be running again (PhysicsClient + worker thread).
// Usage: node bench/physics-node.mjs [--seconds 10] [--no-restart] [--xml FILE]
// --xml: another humanoid.xml (a physics variant, e.g. another <option>); the skeleton stays the shipped one.
// Prints one JSON object. The page measures the same in Chromium via window.humanx.
import { readFileSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { ROOT as root, importCore } from './bundle.mjs';
import { pct, r } from './stats.mjs';

const args = process.argv.slice(2);
const seconds = Number(args[args.indexOf('--seconds') + 1]) || 10;

const core = await importCore(`
export { Simulation } from './workers/physics/simulation.ts';
export { parseSkeletonText } from './src/core/skeleton.ts';
export { stateLayout, POSE } from './src/core/protocol.ts';
export { PhysicsClient } from './src/physics/client.ts';
export { nodeWorker, workerBundle } from './tests/integration/node-worker.ts';
`, 'core');
const mj = await (await import('mujoco')).default();

const xmlFile = args.includes('--xml') ? args[args.indexOf('--xml') + 1] : 'public/models/humanoid.xml';
const xml = readFileSync(resolve(root, xmlFile), 'utf8');
const skeleton = core.parseSkeletonText(readFileSync(join(root, 'public/models/skeleton.json'), 'utf8'), 'public/models/skeleton.json');
const L = core.stateLayout(skeleton.nBodies, skeleton.nJoints, skeleton.nHinges);

const round = (x) => r(x, 3);

function scenario(push) {
  const sim = core.Simulation.load(mj, xml, xmlFile, skeleton);
  for (let i = 0; i < 30; i++) sim.step(); // warm-up: JIT, contacts settle
  const st = new Float64Array(L.length);
  sim.writeState(st, L, false);
  const actor0 = st.slice(L.actorBodies, L.actorBodies + skeleton.nBodies * core.POSE);
  const pose = actor0.slice();
  const n = Math.round(seconds * skeleton.fps), ms = [];
  let contacts = 0, resets = 0;
  const t0 = performance.now();
  for (let i = 0; i < n; i++) {
    if (push) {
      // walk into the reactor at 0.5 m/s and keep walking: sustained contact
      const dz = (0.5 * i) / skeleton.fps;
      for (let b = 0; b < skeleton.nBodies; b++) pose[core.POSE * b + 2] = actor0[core.POSE * b + 2] - dz;
      sim.setActor(pose);
    }
    const r = sim.step();
    if (r.reset) resets++;
    ms.push(r.ms);
    contacts += sim.contactsReactorActor;
  }
  const wall = performance.now() - t0;
  const mean = ms.reduce((a, b) => a + b, 0) / n;
  const out = {
    control_steps: n, substeps: sim.substeps,
    ms_per_control_step: { p50: round(pct(ms, 50)), p95: round(pct(ms, 95)), mean: round(mean), max: round(Math.max(...ms)) },
    real_time_factor: round((n * sim.controlDt * 1000) / wall),
    mean_reactor_actor_contacts: round(contacts / n), resets,
  };
  sim.delete();
  return out;
}

async function restartLatency(mode) {
  const file = await core.workerBundle(root);
  const c = await core.PhysicsClient.create({ xml, xmlFile, skeleton, createWorker: () => core.nodeWorker(file) });
  await new Promise((r) => setTimeout(r, 2000)); // let the standby worker finish loading
  const t0 = performance.now();
  const ready = new Promise((r) => c.on('ready', r));
  c.debugCrash(mode);
  await ready;
  const readyMs = performance.now() - t0;
  const resumed = c.read().simTime;
  while (c.read().simTime <= resumed) await new Promise((r) => setTimeout(r, 2));
  const steppingMs = performance.now() - t0;
  c.dispose();
  return { ready_ms: Math.round(readyMs), stepping_ms: Math.round(steppingMs) };
}

const result = {
  bench: 'physics-node', node: process.version, simulated_seconds_per_scenario: seconds,
  idle: scenario(false),
  push: scenario(true),
};
if (!args.includes('--no-restart')) {
  result.restart_node_worker_threads = {
    heartbeat_timeout_ms: 600,
    throw: await restartLatency('throw'),
    hang: await restartLatency('hang'),
  };
}
console.log(JSON.stringify(result, null, 1));
