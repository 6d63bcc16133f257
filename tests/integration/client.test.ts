/** PhysicsClient against the real worker (in a Node worker thread) and the real MuJoCo WASM. */
import { afterEach, beforeAll, describe, expect, test } from 'vitest';
import { POSE, referenceFrameSize } from '../../src/core/protocol';
import { PhysicsClient, PhysicsLoadError, type PhysicsEvents } from '../../src/physics/client';
import { XML_FILE, skeleton, xml } from './mujoco';
import { nodeWorker, workerBundle } from './node-worker';

let file: string;
let client: PhysicsClient | null = null;
beforeAll(async () => {
  file = await workerBundle();
});
afterEach(() => {
  client?.dispose();
  client = null;
});

const start = (text = xml) =>
  PhysicsClient.create({ xml: text, xmlFile: XML_FILE, skeleton, createWorker: () => nodeWorker(file), heartbeatTimeoutMs: 1500 }); // generous: the test box is a shared 2-core machine

/** Polls until cond() holds; fails after ms. */
async function until(cond: () => boolean, ms: number, what: string): Promise<number> {
  const t0 = performance.now();
  while (!cond()) {
    if (performance.now() - t0 > ms) throw new Error(`timed out after ${ms} ms waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 10));
  }
  return performance.now() - t0;
}

function next<K extends keyof PhysicsEvents>(c: PhysicsClient, type: K): Promise<PhysicsEvents[K]> {
  return new Promise((resolve) => {
    const off = c.on(type, (e) => {
      off();
      resolve(e);
    });
  });
}

describe('PhysicsClient + worker', () => {
  test('runs in real time, publishes consistent state, takes actor poses through shared memory', async () => {
    const c = (client = await start());
    expect(c.substeps).toBe(Math.round(1 / (skeleton.fps * skeleton.simTimestep)));
    const t0 = performance.now();
    await until(() => c.read().simTime >= 0.5, 5000, 'sim time 0.5 s');
    const wall = (performance.now() - t0) / 1000;
    expect(wall).toBeGreaterThan(0.3); // paced to the wall clock, not free-running
    const s = c.read();
    expect(s.controlStep).toBeGreaterThanOrEqual(15);
    expect(s.physicsMs).toBeGreaterThan(0);
    expect(s.raw.every(Number.isFinite)).toBe(true);
    expect(s.reactorJoints[3 * skeleton.jointNames.indexOf('head') + 1]).toBeGreaterThan(1.3);

    const poses = s.actorBodies.slice();
    for (let b = 0; b < skeleton.nBodies; b++) poses[POSE * b] += 2;
    c.setActorPoses(poses);
    await until(() => Math.abs(c.read().actorBodies[0] - poses[0]) < 1e-9, 3000, 'actor pose to arrive');
    expect(() => c.setActorPoses(new Float64Array(5))).toThrow(/expected 168 floats/);

    c.setSettings({ paused: true });
    await until(() => c.read().paused, 3000, 'paused');
    const frozen = c.read().simTime;
    await new Promise((r) => setTimeout(r, 200));
    expect(c.read().simTime).toBe(frozen);
    c.setSettings({ paused: false });
    await until(() => c.read().simTime > frozen, 3000, 'unpaused');
  });

  test('debug-nan: the worker resets the reactor and reports why', async () => {
    const c = (client = await start());
    await until(() => c.read().simTime > 0.2, 5000, 'running');
    const reset = next(c, 'reset');
    c.debugNaN();
    const e = await reset;
    expect(e.reason).toBe('nan');
    expect(e.count).toBe(1);
    await until(() => c.read().resetCount === 1, 3000, 'reset count');
    expect(c.read().raw.every(Number.isFinite)).toBe(true);
  });

  test('reference frames planned before a reset the worker has made since are dropped; later ones are followed', async () => {
    const c = (client = await start());
    await until(() => c.read().simTime > 0.3, 5000, 'running');
    c.resetReactor();
    await until(() => c.read().resetCount === 1, 3000, 'requested reset');
    // the standing reactor's own state, moved 0.4 m along x, for 1 s
    const size = referenceFrameSize(skeleton.nHinges), here = c.read().reactorState.slice(0, size), x0 = here[0];
    const frames = new Float64Array(30 * size);
    for (let f = 0; f < 30; f++) frames.set(here, f * size), (frames[f * size] = x0 + 0.4);
    const after = async () => {
      const t = c.read().simTime;
      await until(() => c.read().simTime > t + 1, 5000, '1 s of sim time');
      return c.read().reactorJoints[0] - x0;
    };
    c.pushReference(frames, { replace: true, resets: 0 });
    expect(Math.abs(await after())).toBeLessThan(0.05);
    c.pushReference(frames, { replace: true, resets: 1 });
    expect(await after()).toBeGreaterThan(0.2);
  });

  for (const mode of ['throw', 'hang'] as const) {
    test(`a crashed worker (${mode}) is restarted and resumes from the last state`, async () => {
      const c = (client = await start());
      await until(() => c.read().simTime > 0.4, 5000, 'running');
      c.resetReactor();
      await until(() => c.read().resetCount === 1, 3000, 'requested reset');
      const poses = c.read().actorBodies.slice();
      for (let b = 0; b < skeleton.nBodies; b++) poses[POSE * b] -= 1.5;
      c.setActorPoses(poses);
      await until(() => Math.abs(c.read().actorBodies[0] - poses[0]) < 1e-9, 3000, 'actor pose');
      const restarted = next(c, 'restart');
      const ready = next(c, 'ready');
      const before = c.read().simTime;
      const pelvis = Array.from(c.read().reactorJoints.subarray(0, 3));
      const t0 = performance.now();
      c.debugCrash(mode);
      const r = await restarted;
      expect(r.restarts).toBe(1);
      await ready;
      const downtime = performance.now() - t0;
      // The ~1 s target is measured by bench/physics-node.mjs; on a loaded 2-core box this only bounds hangs.
      expect(downtime).toBeLessThan(8000);
      const s = c.read();
      expect(c.restarts).toBe(1);
      expect(s.simTime).toBeGreaterThanOrEqual(before - 0.2); // resumed, not restarted from zero
      expect(s.resetCount).toBe(1);
      const moved = Math.hypot(...pelvis.map((x, i) => s.reactorJoints[i] - x));
      expect(moved).toBeLessThan(0.05); // the reactor is where it was, not re-spawned
      expect(s.actorBodies[0]).toBeCloseTo(poses[0], 9); // the input buffer outlives the worker
      const resumedAt = s.simTime;
      await until(() => c.read().simTime > resumedAt + 0.2, 8000, 'stepping again');
      expect(c.read().reactorJoints[3 * skeleton.jointNames.indexOf('head') + 1]).toBeGreaterThan(1.3);
    });
  }

  test('a model MuJoCo cannot compile rejects create() with the file and the reason', async () => {
    const err = await start(xml.replace('<worldbody>', '<worldbody><geom type="nonsense"/>')).catch((e) => e);
    expect(err).toBeInstanceOf(PhysicsLoadError);
    expect(err.file).toBe(XML_FILE);
    expect(err.problem).toMatch(/nonsense|invalid|unrecognized|type/i);
  });
});
