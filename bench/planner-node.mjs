#!/usr/bin/env node
// Planner benchmark in Node: the page's planner core (workers/planner/engine.ts: features, DDIM on
// planner.onnx in onnxruntime-web's WASM backend, foot steps, IK) on this machine with nothing else
// running, so the page's figures (`npm run bench`, where Chromium's software renderer and the physics
// worker share the cores) can be split into the planner's own cost and the machine's contention.
// History: the bundled handshake clip's first 20 frames; prompted plans use the "Shake my hand" preset
// (classifier-free guidance: each denoiser call is a batch of 2).
// Usage: node bench/planner-node.mjs [--plans 30] [--threads 1]. Prints one JSON object.
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { ROOT as root, importCore } from './bundle.mjs';
import { pct, r } from './stats.mjs';

const args = process.argv.slice(2);
const opt = (name, dflt) => (args.includes(name) ? Number(args[args.indexOf(name) + 1]) : dflt);
const plans = opt('--plans', 30), threads = opt('--threads', 1);

const core = await importCore(`
export { PlannerEngine } from './workers/planner/engine.ts';
export { parseSidecarText } from './src/planner/sidecar.ts';
export { parsePresets } from './src/planner/prompts.ts';
export { parseSkeletonText } from './src/core/skeleton.ts';
`, 'planner');

const file = (f) => readFileSync(join(root, f));
const sidecar = core.parseSidecarText(file('public/models/planner.json').toString(), 'public/models/planner.json');
const skeleton = core.parseSkeletonText(file('public/models/skeleton.json').toString(), 'public/models/skeleton.json');
const presets = core.parsePresets(JSON.parse(file('public/models/prompts.json')), 'public/models/prompts.json', sidecar.textDim);
const shake = presets.find((p) => /shake/i.test(p.label));
const engine = await core.PlannerEngine.create({
  model: new Uint8Array(file('public/models/planner.onnx')), modelFile: 'public/models/planner.onnx', sidecar, skeleton, threads,
});
const clip = JSON.parse(file('public/clips/handshake.json'));
const history = Float32Array.from(clip.positions.slice(0, sidecar.history).flat(3));

async function run(steps, text) {
  for (let i = 0; i < 3; i++) await engine.plan({ history, text, steps, seed: i }); // JIT warm-up
  const ms = { total: [], sample: [], ik: [] };
  for (let i = 0; i < plans; i++) {
    const p = await engine.plan({ history, text, steps, seed: 100 + i });
    for (const k in ms) ms[k].push(p.ms[k]);
  }
  return Object.fromEntries(Object.entries(ms).map(([k, v]) => [k, { p50: r(pct(v, 50)), p95: r(pct(v, 95)) }]));
}

const result = {
  bench: 'planner-node', node: process.version, backend: engine.backend, threads, plans_per_setting: plans,
  'unprompted, 1 DDIM step': await run(1, null),
  'unprompted, 2 DDIM steps': await run(2, null),
  [`"${shake.label}" (guided, batch 2), 2 DDIM steps`]: await run(2, shake.embedding),
};
engine.dispose();
console.log(JSON.stringify(result, null, 1));
