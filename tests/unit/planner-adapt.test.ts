// PlannerClient's real-time discipline on a scripted worker and physics clock: plans that
// take much of the stride's period in simulated time make it degrade (a longer stride, then
// fewer DDIM steps), fast ones make it recover; a page slowed down (settings.timeScale < 1)
// gives the same wall latency less simulated time, so the planner keeps full quality there.
import { readFileSync } from 'node:fs';
import { expect, test } from 'vitest';
import { createState, layoutForSkeleton } from '../../src/core/protocol';
import { parseSkeletonText } from '../../src/core/skeleton';
import { PlannerClient, type WorkerLike } from '../../src/planner/client';
import type { FromPlanner, ToPlanner } from '../../src/planner/protocol';
import { parseSidecarText } from '../../src/planner/sidecar';

const read = (p: string) => readFileSync(new URL(p, import.meta.url), 'utf8');
const skel = parseSkeletonText(read('../../public/models/skeleton.json'), 'skeleton.json');
const sc = parseSidecarText(read('../../public/models/planner.json'), 'planner.json');

/** A worker that answers every plan at once (or after `wallMs` of wall time); `onPlan` moves the physics clock meanwhile. */
function scriptedWorker(onPlan: () => void, wallMs = 0): WorkerLike {
  let listener: ((ev: { data: FromPlanner }) => void) | null = null;
  const reply = (m: FromPlanner) => (wallMs > 0 && m.type === 'plan' ? setTimeout(() => listener?.({ data: m }), wallMs) : queueMicrotask(() => listener?.({ data: m })));
  return {
    addEventListener: (type, fn) => void (type === 'message' && (listener = fn)),
    terminate: () => void (listener = null),
    postMessage: (m: unknown) => {
      const msg = m as ToPlanner;
      if (msg.type === 'init') reply({ type: 'ready', backend: 'wasm', threads: 1, callMs: 1 });
      if (msg.type === 'plan') {
        onPlan();
        const size = 7 + skel.nHinges;
        reply({
          type: 'plan', id: msg.id, steps: msg.steps, ms: { encode: 0, sample: 0, ik: 0, total: 0 },
          future: new Float64Array(sc.future * 2 * skel.nJoints * 3), reference: new Float64Array(sc.future * size),
        });
      }
    },
  };
}

/** Runs `plans` plans; each takes `took` simulated seconds. → the steps and stride after each. */
async function run(took: number, plans: number, client?: { c: PlannerClient; state: ReturnType<typeof createState>; clock: { took: number } }) {
  const state = client?.state ?? createState(layoutForSkeleton(skel));
  const clock = client?.clock ?? { took };
  clock.took = took;
  state.seq = 1;
  state.reactorJoints.fill(1);
  const physics = { pushReference: () => {}, clearReference: () => {}, read: () => state };
  const c = client?.c ?? new PlannerClient({
    model: new ArrayBuffer(8), modelFile: 'planner.onnx', sidecar: sc, skeleton: skel, physics,
    createWorker: () => scriptedWorker(() => (state.simTime += clock.took)), standby: false,
  });
  const seen: { steps: number; stride: number }[] = [];
  for (let made = c.plansMade; seen.length < plans; ) {
    state.controlStep += 1;
    state.simTime += 1 / sc.fps;
    c.update(state);
    await new Promise((r) => setTimeout(r, 0));
    if (c.plansMade > made) {
      made = c.plansMade;
      seen.push({ steps: c.steps, stride: c.stride });
    }
  }
  return { c, state, clock, seen };
}

test('slow plans (in sim time) lengthen the stride, then cut steps; fast plans recover both', async () => {
  const stride = sc.strideDefault;
  // each plan takes as long as the longest stride's period: slow at every stride
  const probe = new PlannerClient({
    model: new ArrayBuffer(8), modelFile: 'planner.onnx', sidecar: sc, skeleton: skel, standby: false,
    physics: { pushReference: () => {}, clearReference: () => {}, read: () => createState(layoutForSkeleton(skel)) },
    createWorker: () => scriptedWorker(() => {}),
  });
  const maxStride = Math.max(stride, sc.future - 2 * probe.getSettings().fade);
  probe.dispose();
  const slow = await run(maxStride / sc.fps, 12);
  expect(slow.seen[0]).toEqual({ steps: sc.steps, stride: stride + 5 });
  expect(slow.seen.find((s) => s.steps < sc.steps)?.stride).toBe(maxStride);
  expect(slow.seen.at(-1)).toEqual({ steps: 1, stride: maxStride });
  expect(slow.c.mode).toBe('degraded');
  const fast = await run(0.05 * stride / sc.fps, 40, slow);
  expect(fast.seen.at(-1)).toEqual({ steps: sc.steps, stride });
  expect(fast.c.mode).toBe('full');
  slow.c.dispose();
});

test('on a page at a quarter of real time, plans taking 0.9 of the stride\'s period in wall time keep full quality', async () => {
  // the page's clock: sim time runs at SCALE × the wall clock; a plan takes WALL_MS of wall time, a quarter
  // of that in sim time (a wall-clock rule would see 0.9 of the period and degrade)
  const SCALE = 0.25, WALL_MS = (900 * sc.strideDefault) / sc.fps;
  const state = createState(layoutForSkeleton(skel));
  state.seq = 1;
  state.reactorJoints.fill(1);
  const c = new PlannerClient({
    model: new ArrayBuffer(8), modelFile: 'planner.onnx', sidecar: sc, skeleton: skel, standby: false,
    physics: { pushReference: () => {}, clearReference: () => {}, read: () => state },
    createWorker: () => scriptedWorker(() => {}, WALL_MS),
  });
  const t0 = performance.now(), seen: { steps: number; stride: number }[] = [];
  for (let made = 0; seen.length < 3; ) {
    state.simTime = (SCALE * (performance.now() - t0)) / 1000;
    state.controlStep = Math.floor(state.simTime * sc.fps);
    c.update(state);
    await new Promise((r) => setTimeout(r, 5));
    if (c.plansMade > made) {
      made = c.plansMade;
      seen.push({ steps: c.steps, stride: c.stride });
    }
  }
  expect(c.planMs.every((ms) => ms >= 0.8 * WALL_MS)).toBe(true); // the plans did take that wall time
  expect(seen.every((s) => s.steps === sc.steps && s.stride === sc.strideDefault)).toBe(true);
  expect(c.mode).toBe('full');
  c.dispose();
}, 30_000);
