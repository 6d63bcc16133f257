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

/** A worker that answers every plan at once; `onPlan` moves the physics clock meanwhile. */
function scriptedWorker(onPlan: () => void): WorkerLike {
  let listener: ((ev: { data: FromPlanner }) => void) | null = null;
  const reply = (m: FromPlanner) => queueMicrotask(() => listener?.({ data: m }));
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

test('the same plans on a page at a tenth of real time keep full quality', async () => {
  // a plan that takes 0.9 of the period in wall time at timeScale 1 takes a tenth of that in sim time at 0.1
  const r = await run((0.9 * sc.strideDefault) / sc.fps / 10, 10);
  expect(r.seen.every((s) => s.steps === sc.steps && s.stride === sc.strideDefault)).toBe(true);
  expect(r.c.mode).toBe('full');
  r.c.dispose();
});
