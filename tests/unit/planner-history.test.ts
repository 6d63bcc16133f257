import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { createState, layoutForSkeleton, referenceFrameSize } from '../../src/core/protocol';
import { parseSkeletonText } from '../../src/core/skeleton';
import { PlannerClient, type PlannerSettings, type WorkerLike } from '../../src/planner/client';
import { alignHistory, keepBoneLengths, trustPlan } from '../../src/planner/history';
import type { FromPlanner, ToPlanner } from '../../src/planner/protocol';
import { parseSidecarText } from '../../src/planner/sidecar';

// three joints, pelvis first (Y-up)
const plan = [0, 1, 0, 0.1, 1.5, 0, -0.2, 0.5, 0.3];
/** the plan's pose moved by (dx, dz) over the floor, its pelvis sunk by `sag` and an arm off by `arm` */
const body = (dx: number, dz: number, sag = 0, arm = 0) =>
  Float64Array.from(plan.map((v, i) => v + (i % 3 === 0 ? dx : i % 3 === 2 ? dz : i === 1 ? -sag : 0) + (i === 6 ? arm : 0)));

describe('trustPlan: the planner sees its own plan, moved to where the body is', () => {
  it('a body within the deadband of its plan: the plan exactly (sag and arm error ignored)', () => {
    const sim = body(0.06, 0.05, 0.2, 0.3);
    expect(trustPlan(sim, plan, 0.1)).toBe(0);
    expect([...sim]).toEqual(plan);
  });

  it('displaced beyond twice the deadband: the plan\'s posture at the body\'s place', () => {
    const sim = body(0.3, -0.2, 0.25);
    expect(trustPlan(sim, plan, 0.1)).toBe(1);
    const want = body(0.3, -0.2);
    for (let i = 0; i < plan.length; i++) expect(sim[i]).toBeCloseTo(want[i], 12);
  });

  it('in between: a share of the displacement that grows with it', () => {
    const sim = body(0.15, 0); // α = 0.15 / 0.1 − 1 = 0.5
    expect(trustPlan(sim, plan, 0.1)).toBeCloseTo(0.5, 12);
    const want = body(0.075, 0);
    for (let i = 0; i < plan.length; i++) expect(sim[i]).toBeCloseTo(want[i], 12);
  });

  it('deadband 0: the simulated body as it is (the paper\'s literal loop)', () => {
    const sim = body(0.01, 0.02, 0.1, 0.2), want = [...sim];
    expect(trustPlan(sim, plan, 0)).toBe(1);
    expect([...sim]).toEqual(want);
  });
});

describe('alignHistory: one shift for every plan-built frame, the latest', () => {
  it('frames shifted 0, 0.1 and 0.2 m end at the last one\'s; a frame that is the body itself is left alone', () => {
    const frame = 2 * plan.length, at = plan.length; // (actor, reactor) frames of three joints
    const history = new Float32Array(4 * frame);
    const shifts = Float32Array.from([0, 0, NaN, NaN, 0.1, -0.05, 0.2, -0.1]);
    for (let h = 0; h < 4; h++) history.set(body(shifts[2 * h] || 0, shifts[2 * h + 1] || 0), h * frame + at);
    history[0] = 7; // an actor value: never moved
    const before = history.slice();
    alignHistory(history, shifts, frame, at, 3);
    const want = body(0.2, -0.1);
    for (const h of [0, 2, 3]) for (let i = 0; i < plan.length; i++) expect(history[h * frame + at + i]).toBeCloseTo(want[i], 6);
    expect([...history.subarray(frame, 2 * frame)]).toEqual([...before.subarray(frame, 2 * frame)]);
    expect(history[0]).toBe(7);
  });

  it('a last frame that is the body itself: nothing moves', () => {
    const history = Float32Array.from({ length: 2 * plan.length }, (_, i) => i);
    const before = history.slice();
    alignHistory(history, Float32Array.from([0.3, 0, NaN, NaN]), plan.length, 0, 3);
    expect([...history]).toEqual([...before]);
  });
});

const read = (p: string) => readFileSync(new URL(p, import.meta.url), 'utf8');
const skel = parseSkeletonText(read('../../public/models/skeleton.json'), 'skeleton.json');
const sc = parseSidecarText(read('../../public/models/planner.json'), 'planner.json');
const J3 = skel.nJoints * 3, P = Object.keys(sc.people).length;

/** A planner worker that is ready at once and hands each plan request to onPlan; deliver() answers for it. */
function scriptedWorker(onPlan: (m: Extract<ToPlanner, { type: 'plan' }>) => void) {
  let listener: ((ev: { data: FromPlanner }) => void) | null = null;
  const deliver = (m: FromPlanner) => listener?.({ data: m });
  const worker: WorkerLike = {
    addEventListener: (type, fn) => void (type === 'message' && (listener = fn)),
    terminate: () => void (listener = null),
    postMessage: (m: unknown) => {
      const msg = m as ToPlanner;
      if (msg.type === 'init') queueMicrotask(() => deliver({ type: 'ready', backend: 'wasm', threads: 1, callMs: 1 }));
      if (msg.type === 'plan') onPlan(msg);
    },
  };
  return { worker, deliver };
}

/** The worker's answer to request `id`: every future joint of both people at `fill`, a zero reference. */
function planAnswer(id: number, fill = 0): Extract<FromPlanner, { type: 'plan' }> {
  return {
    type: 'plan', id, steps: sc.steps, ms: { encode: 0, sample: 0, ik: 0, total: 0 },
    future: new Float64Array(sc.future * P * J3).fill(fill), reference: new Float64Array(sc.future * referenceFrameSize(skel.nHinges)),
  };
}

/** A PlannerClient on `worker` reading `state` (published, at control step 0); step() takes one control step. */
function plannerLoop(worker: WorkerLike, pushReference: () => void = () => {}, settings: Partial<PlannerSettings> = {}) {
  const state = createState(layoutForSkeleton(skel));
  state.seq = 1;
  const c = new PlannerClient({
    model: new ArrayBuffer(8), modelFile: 'planner.onnx', sidecar: sc, skeleton: skel,
    physics: { pushReference, clearReference: () => {}, read: () => state }, createWorker: () => worker, standby: false, settings,
  });
  const step = async () => {
    state.controlStep += 1;
    state.simTime += 1 / sc.fps;
    c.update(state);
    await new Promise((r) => setTimeout(r, 0));
  };
  return { state, c, step };
}

// The history across a plan switch, on PlannerClient with a scripted worker whose every plan holds the
// reactor still at its own place (plan n at x = 0.02·n, all within the deadband): plans answer `LATE`
// control steps after they are asked for, one step before the next request is due.
describe('the history across plan switches: cross-faded as the physics reference is', () => {
  const STEP = 0.02;

  it('no frame-to-frame jump as large as the plans\' offset, also in the last history frame', async () => {
    const LATE = sc.strideDefault - 1;
    const asked: { id: number; at: number; history: Float32Array }[] = [];
    const { worker, deliver } = scriptedWorker((msg) => asked.push({ id: msg.id, at: state.controlStep, history: msg.history }));
    const { state, c, step } = plannerLoop(worker);
    state.reactorJoints.fill(0);
    const answered = new Set<number>();
    while (asked.length < 6) {
      await step();
      for (const q of asked)
        if (!answered.has(q.id) && state.controlStep - q.at >= LATE) {
          answered.add(q.id);
          const answer = planAnswer(q.id);
          for (let f = 0; f < sc.future; f++)
            for (let j = 0; j < skel.nJoints; j++) answer.future[((f * P + sc.people.reactor) * J3) + 3 * j] = STEP * q.id;
          deliver(answer);
        }
    }
    const f = 2 * J3, at = sc.people.reactor * J3;
    for (const q of asked.slice(3)) {
      const x = Array.from({ length: sc.history }, (_, i) => q.history[i * f + at]);
      const jumps = x.slice(1).map((v, i) => Math.abs(v - x[i]));
      expect(x.at(-1)).toBeGreaterThan(x[0]); // the switch is in the history
      expect(Math.max(...jumps)).toBeLessThan(0.5 * STEP);
    }
    c.dispose();
  });
});

// A body creeping off a plan that stands still, beyond the deadband: shifted frame by frame the history reads as a
// walk, which the planner continues (a page recording: the reference from standing to 1.6 m/s in 2 s).
describe('a body creeping off a still plan', () => {
  const creep = async (historyOneShift: boolean) => {
    const asked: { id: number; history: Float32Array }[] = [];
    const { worker, deliver } = scriptedWorker((msg) => asked.push({ id: msg.id, history: msg.history }));
    const { state, c, step } = plannerLoop(worker, () => {}, { historyOneShift });
    state.reactorJoints.fill(0);
    while (asked.length < 1) await step();
    deliver(planAnswer(asked[0].id)); // every plan: the reactor still at x = 0
    let x = 0.3;
    while (asked.length < 3) {
      x += 0.01; // 0.3 m/s at 30 Hz, beyond twice the deadband from the plan
      for (let j = 0; j < skel.nJoints; j++) state.reactorJoints[3 * j] = x;
      await step();
      if (asked.length > c.plansMade) deliver(planAnswer(asked.at(-1)!.id));
    }
    c.dispose();
    const f = 2 * J3, at = sc.people.reactor * J3, h = asked[2].history;
    return { first: h[at], last: h[(sc.history - 1) * f + at], x };
  };

  it('one shift: the history stands where the body is now', async () => {
    const { first, last, x } = await creep(true);
    expect(last).toBeCloseTo(x, 5);
    expect(first).toBeCloseTo(last, 5);
  });

  it('shifted frame by frame (historyOneShift off): the history walks, as the body crept', async () => {
    const { first, last } = await creep(false);
    expect(last - first).toBeGreaterThan(0.5 * 0.01 * (sc.history - 1));
  });
});

// A reset moves the body; the plan asked for before it was planned from where the body was. In the page's calm
// test, followed after the reset, it dragged the reactor towards its old place with the assist at its cap.
describe('a reset: the plan in flight from before it is dropped', () => {
  it('its answer is not followed; the next plan is asked for from the body after the reset', async () => {
    const asked: { id: number; history: Float32Array }[] = [];
    const { worker, deliver } = scriptedWorker((msg) => asked.push({ id: msg.id, history: msg.history }));
    const answer = (id: number) => deliver(planAnswer(id));
    const pushed: number[] = [];
    const { state, c, step } = plannerLoop(worker, () => void pushed.push(state.resetCount));
    state.reactorJoints.fill(2); // the body before the reset
    while (asked.length < 1) await step();
    state.resetCount += 1;
    state.reactorJoints.fill(0); // stood up elsewhere
    await step();
    answer(asked[0].id);
    expect(c.plansMade).toBe(0);
    expect(pushed).toEqual([]);
    while (asked.length < 2) await step();
    const at = sc.people.reactor * J3;
    expect(asked[1].history[at]).toBe(0); // planned from the body after the reset
    answer(asked[1].id);
    expect(c.plansMade).toBe(1);
    expect(pushed).toEqual([1]);
    c.dispose();
  });
});

// The physics publishes a reset without taking a control step. Seen in a step the client had already taken in,
// the reset left the history as it was, and the next request (due at once: there is no plan after a reset)
// carried the whole pre-reset history. In the page's calm test that history was a fallen body's.
describe('a reset published within a control step already taken in', () => {
  it('the next request is planned from the body after the reset, every history frame', async () => {
    const asked: { id: number; history: Float32Array }[] = [];
    const { worker, deliver } = scriptedWorker((msg) => asked.push({ id: msg.id, history: msg.history }));
    const { state, c, step } = plannerLoop(worker);
    state.reactorJoints.fill(2); // the body before the reset
    while (asked.length < 1) await step();
    deliver(planAnswer(asked[0].id, 2));
    expect(c.plansMade).toBe(1);
    state.resetCount += 1;
    state.reactorJoints.fill(0); // stood up elsewhere, in the same control step
    c.update(state);
    expect(asked.length).toBe(2);
    const f = 2 * J3, at = sc.people.reactor * J3;
    const reactorFrames = Array.from({ length: sc.history }, (_, i) => Array.from(asked[1].history.subarray(i * f + at, i * f + at + J3)));
    expect(reactorFrames.flat().every((v) => v === 0)).toBe(true);
    c.dispose();
  });
});

const boneLength = (f: ArrayLike<number>, j: number) => {
  const p = skel.parents[j];
  return Math.hypot(f[3 * j] - f[3 * p], f[3 * j + 1] - f[3 * p + 1], f[3 * j + 2] - f[3 * p + 2]);
};
const RIGHT_ANKLE = skel.jointNames.indexOf('right_ankle'), RIGHT_FOOT = skel.jointNames.indexOf('right_foot');
/** the rest pose with the right shin `by` m longer, the foot carried along (the plans' legs grow so) */
const longShin = (by: number) => {
  const f = Float64Array.from(skel.rest), k = skel.parents[RIGHT_ANKLE];
  const dir = [0, 1, 2].map((a) => skel.rest[3 * RIGHT_ANKLE + a] - skel.rest[3 * k + a]), n = Math.hypot(...dir);
  for (const j of [RIGHT_ANKLE, RIGHT_FOOT]) for (let a = 0; a < 3; a++) f[3 * j + a] += (by * dir[a]) / n;
  return f;
};

describe('keepBoneLengths: a plan frame with the skeleton\'s bones', () => {
  it('a shin 5 cm long is made the skeleton\'s again along its own direction, and the foot comes up with the ankle', () => {
    const f = longShin(0.05), before = f.slice();
    keepBoneLengths(f, skel.parents, skel.offsets);
    for (let j = 1; j < skel.nJoints; j++) expect(boneLength(f, j)).toBeCloseTo(boneLength(skel.rest, j), 9);
    for (let i = 0; i < 3 * skel.nJoints; i++) expect(f[i]).toBeCloseTo(skel.rest[i], 9);
    expect(before[3 * RIGHT_FOOT + 1]).toBeLessThan(skel.rest[3 * RIGHT_FOOT + 1] - 0.04);
  });

  it('a bent pose keeps its directions: only lengths change', () => {
    const f = Float64Array.from(skel.rest, (v, i) => v * (1.03 + 0.01 * Math.sin(i))), before = f.slice();
    keepBoneLengths(f, skel.parents, skel.offsets);
    for (let j = 1; j < skel.nJoints; j++) {
      const p = skel.parents[j], len = boneLength(f, j), was = boneLength(before, j);
      expect(len).toBeCloseTo(Math.hypot(skel.offsets[3 * j], skel.offsets[3 * j + 1], skel.offsets[3 * j + 2]), 9);
      for (let a = 0; a < 3; a++) expect((f[3 * j + a] - f[3 * p + a]) / len).toBeCloseTo((before[3 * j + a] - before[3 * p + a]) / was, 9);
    }
    expect([...f.subarray(0, 3)]).toEqual([...before.subarray(0, 3)]);
  });
});

// Plans whose right shin is 5 cm long (the planner's legs grew so in the idle gate): the history the planner is told is
// its own posture with the skeleton's bones, unless historyBoneLengths is off.
describe('the history of plans with a long shin', () => {
  const shinInHistory = async (historyBoneLengths: boolean) => {
    const asked: { id: number; history: Float32Array }[] = [];
    const { worker, deliver } = scriptedWorker((msg) => asked.push({ id: msg.id, history: msg.history }));
    const { state, c, step } = plannerLoop(worker, () => {}, { historyBoneLengths });
    state.reactorJoints.set(skel.rest);
    const long = longShin(0.05);
    const answer = (id: number) => {
      const a = planAnswer(id);
      for (let f = 0; f < sc.future; f++) a.future.set(long, (f * P + sc.people.reactor) * J3);
      deliver(a);
    };
    while (asked.length < 1) await step();
    answer(asked[0].id);
    while (asked.length < 3) {
      await step();
      if (asked.length > c.plansMade) answer(asked.at(-1)!.id);
    }
    c.dispose();
    const at = sc.people.reactor * J3, last = (sc.history - 1) * 2 * J3 + at;
    return boneLength(asked[2].history.subarray(last, last + J3), RIGHT_ANKLE);
  };

  it('the skeleton\'s shin with historyBoneLengths (the default)', async () => {
    expect(await shinInHistory(true)).toBeCloseTo(boneLength(skel.rest, RIGHT_ANKLE), 5);
  });

  it('the plan\'s long shin without it', async () => {
    expect(await shinInHistory(false)).toBeCloseTo(boneLength(skel.rest, RIGHT_ANKLE) + 0.05, 5);
  });
});
