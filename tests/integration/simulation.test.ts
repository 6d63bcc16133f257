/** The physics core on the real MuJoCo WASM: standing, contact, reference tracking, faults. */
import { describe, expect, test } from 'vitest';
import { POSE, SCALAR, referenceFrameSize, stateLayout } from '../../src/core/protocol';
import { ModelError, Simulation } from '../../workers/physics/simulation';
import { XML_FILE, mujoco, newSimulation, skeleton as s, xml } from './mujoco';

const L = stateLayout(s.nBodies, s.nJoints, s.nHinges);
const J = (name: string) => s.jointNames.indexOf(name);
const HEAD = J('head');
const steps = (seconds: number) => Math.round(seconds * s.fps);

function snapshot(sim: Simulation): Float64Array {
  const out = new Float64Array(L.length);
  sim.writeState(out, L, false);
  return out;
}

describe('Simulation (MuJoCo WASM)', () => {
  test('control rate comes from skeleton.json fps and the XML timestep', async () => {
    const sim = await newSimulation();
    expect(sim.substeps).toBe(Math.round(1 / (s.fps * s.simTimestep)));
    expect(sim.controlDt).toBeCloseTo(1 / s.fps, 6);
    sim.delete();
  });

  test('with root assist the reactor stands for 10 s on the idle reference; without, it falls', async () => {
    const sim = await newSimulation();
    let minHead = Infinity, maxForce = 0;
    for (let i = 0; i < steps(10); i++) {
      expect(sim.step().reset).toBeUndefined();
      minHead = Math.min(minHead, sim.reactorBodyPosition(HEAD)[1]);
      maxForce = Math.max(maxForce, sim.assistForce);
    }
    expect(minHead).toBeGreaterThan((1.3 / 1.7) * s.height);
    expect(sim.contactsReactorFloor).toBeGreaterThan(0);
    expect(sim.contactsReactorActor).toBe(0); // the actor starts 1.5 m away
    expect(maxForce).toBeLessThanOrEqual(sim.settings.assistMaxForce);
    expect(sim.simTime).toBeCloseTo(10, 6);
    sim.delete();

    const free = await newSimulation();
    free.setSettings({ assist: 0 });
    for (let i = 0; i < steps(10); i++) free.step();
    expect(free.assistForce).toBe(0);
    expect(free.reactorBodyPosition(HEAD)[1]).toBeLessThan(1.0);
    free.delete();
  });

  test('the actor walking into the reactor makes contact and pushes it back; the assist stays within its cap', async () => {
    const sim = await newSimulation();
    sim.setSettings({ assistMaxForce: 300 });
    for (let i = 0; i < steps(1); i++) sim.step();
    const before = snapshot(sim);
    const actor0 = before.slice(L.actorBodies, L.actorBodies + s.nBodies * POSE);
    const p0 = sim.reactorBodyPosition(0);
    const gap = actor0[2] - p0[2]; // actor pelvis in front of the reactor (+Z)
    expect(gap).toBeGreaterThan(1);
    const pose = actor0.slice();
    let contacts = 0, maxForce = 0;
    for (let i = 0; i < steps(3); i++) {
      const dz = Math.min(1, i / steps(1.5)) * (gap - 0.1);
      for (let b = 0; b < s.nBodies; b++) pose[POSE * b + 2] = actor0[POSE * b + 2] - dz;
      sim.setActor(pose);
      expect(sim.step().reset).toBeUndefined();
      contacts = Math.max(contacts, sim.contactsReactorActor);
      maxForce = Math.max(maxForce, sim.assistForce);
    }
    const p1 = sim.reactorBodyPosition(0);
    expect(contacts).toBeGreaterThan(0);
    expect(p0[2] - p1[2]).toBeGreaterThan(0.05); // pushed backward (−Z), more than a few cm
    expect(maxForce).toBeLessThanOrEqual(300 + 1e-9);
    // the mocap bodies went where they were told (Y-up in, Y-up out)
    const after = snapshot(sim);
    expect(after[L.actorBodies + 2]).toBeCloseTo(pose[2], 9);
    expect(after[L.actorJoints + 2]).toBeCloseTo(pose[2], 9);
    sim.delete();
  });

  test('tracks a queued reference (arm up, root forward), then returns to the idle reference', async () => {
    const sim = await newSimulation();
    for (let i = 0; i < steps(0.5); i++) sim.step();
    const size = referenceFrameSize(s.nHinges), n = steps(2);
    const frames = new Float64Array(n * size);
    const p0 = sim.reactorBodyPosition(0), foot0 = sim.reactorBodyPosition(J('left_foot'));
    const shoulder = 3 * (J('left_shoulder') - 1);
    for (let f = 0; f < n; f++) {
      const o = f * size, u = Math.min(1, f / steps(1));
      frames.set([p0[0], s.rest[1], p0[2] + 0.3 * u, 1, 0, 0, 0], o);
      frames.set(s.defaultPose, o + 7);
      frames[o + 7 + shoulder + 2] = 0; // left arm straight out (T-pose) instead of down
    }
    sim.setReference(frames, undefined, true);
    expect(sim.queuedFrames()).toBe(n);
    for (let i = 0; i < steps(1.5); i++) sim.step();
    expect(sim.queuedFrames()).toBeGreaterThan(0);
    expect(sim.queuedFrames()).toBeLessThan(n);
    const wrist = sim.reactorBodyPosition(J('left_wrist')), sh = sim.reactorBodyPosition(J('left_shoulder'));
    expect(Math.abs(wrist[1] - sh[1])).toBeLessThan(0.15); // arm roughly horizontal
    expect(sim.reactorBodyPosition(0)[2] - p0[2]).toBeGreaterThan(0.15); // root followed forward
    for (let i = 0; i < steps(1.5); i++) sim.step();
    expect(sim.queuedFrames()).toBe(0);
    const wrist2 = sim.reactorBodyPosition(J('left_wrist')), sh2 = sim.reactorBodyPosition(J('left_shoulder'));
    expect(sh2[1] - wrist2[1]).toBeGreaterThan(0.3); // back to arms down
    expect(sim.resetCount).toBe(0);
    // reset where it is: it stays forward; reset home: back where it started, facing the same way
    sim.reset();
    expect(sim.reactorBodyPosition(0)[2] - p0[2]).toBeGreaterThan(0.15);
    sim.reset('request', true);
    const home = sim.reactorBodyPosition(0), foot = sim.reactorBodyPosition(J('left_foot'));
    expect(Math.hypot(home[0] - p0[0], home[2] - p0[2])).toBeLessThan(0.05);
    // the same heading: the left foot sits where it sat relative to the pelvis
    expect(Math.hypot(foot[0] - home[0] - (foot0[0] - p0[0]), foot[2] - home[2] - (foot0[2] - p0[2]))).toBeLessThan(0.05);
    expect(sim.resetCount).toBe(2);
    sim.delete();
  });

  test('the root assist follows a moving reference without braking against it (its damper tracks the reference velocity)', async () => {
    const sim = await newSimulation();
    for (let i = 0; i < steps(0.5); i++) sim.step();
    const size = referenceFrameSize(s.nHinges), n = steps(3), speed = 0.3; // m/s, a slow walk's pace
    const p0 = sim.reactorBodyPosition(0), frames = new Float64Array(n * size);
    for (let f = 0; f < n; f++) {
      frames.set([p0[0], s.rest[1], p0[2] + (speed * f) / s.fps, 1, 0, 0, 0], f * size);
      frames.set(s.defaultPose, f * size + 7);
    }
    sim.setReference(frames, undefined, true);
    for (let i = 0; i < steps(2); i++) sim.step();
    const lag = p0[2] + speed * 2 - sim.reactorBodyPosition(0)[2];
    console.log(`assist lag behind a ${speed} m/s reference after 2 s: ${lag.toFixed(3)} m`);
    expect(lag).toBeLessThan(0.06); // a damper toward rest would hold it 2ζv/ω = 0.1 m behind
    sim.delete();
  });

  test('reference queue: replace, append after the last frame, append cutting at t0; played against sim time', async () => {
    const sim = await newSimulation();
    const size = referenceFrameSize(s.nHinges);
    const frames = (n: number, tag: number) => {
      const f = new Float64Array(n * size);
      for (let i = 0; i < n; i++) {
        f.set([0, s.rest[1], 0, 1, 0, 0, 0], i * size);
        f.set(s.defaultPose, i * size + 7);
        f[i * size + 7 + 3 * (J('neck') - 1)] = tag; // a harmless marker on the neck's x hinge
      }
      return f;
    };
    sim.setReference(frames(10, 0.1), 0, true);
    expect(sim.queuedFrames()).toBe(9); // frame 0 is at t = 0 = now
    sim.setReference(frames(5, 0.2), undefined, false);
    expect(sim.queuedFrames()).toBe(14);
    sim.setReference(frames(4, 0.3), 6 / s.fps, false); // replaces frames 6.. of the queue
    expect(sim.queuedFrames()).toBe(9);
    sim.setReference(frames(3, 0.4), undefined, true);
    expect(sim.queuedFrames()).toBe(3);
    for (let i = 0; i < 2; i++) sim.step();
    expect(sim.queuedFrames()).toBe(1);
    sim.step();
    expect(sim.queuedFrames()).toBe(0);
    expect(() => sim.setReference(new Float64Array(size + 1), undefined, true)).toThrow(/multiple of 70/);
    sim.delete();
  });

  test('NaN in qvel resets the reactor standing where it was, and it stays finite', async () => {
    const sim = await newSimulation();
    const actor = snapshot(sim).slice(L.actorBodies, L.actorBodies + s.nBodies * POSE);
    for (let b = 0; b < s.nBodies; b++) actor[POSE * b] += 2; // move the actor aside: resets must keep it there
    sim.setActor(actor);
    const shifted = new Float64Array(L.length);
    sim.writeState(shifted, L, false);
    shifted[L.reactorState] = 0.7; // stand somewhere else than the origin
    shifted[L.reactorState + 2] = -0.4;
    sim.resume(shifted, L);
    for (let i = 0; i < steps(1); i++) sim.step();
    const p0 = sim.reactorBodyPosition(0);
    sim.injectNaN();
    expect(sim.step().reset).toBe('nan');
    expect(sim.resetCount).toBe(1);
    for (let i = 0; i < steps(2); i++) expect(sim.step().reset).toBeUndefined();
    const st = snapshot(sim);
    expect(st.every(Number.isFinite)).toBe(true);
    const p1 = sim.reactorBodyPosition(0);
    expect(Math.hypot(p1[0] - p0[0], p1[2] - p0[2])).toBeLessThan(0.05);
    expect(sim.reactorBodyPosition(HEAD)[1]).toBeGreaterThan(1.3);
    expect(st[L.actorBodies]).toBeCloseTo(actor[0], 9);
    expect(st[L.scalars + SCALAR.RESET_COUNT]).toBe(1);
    sim.delete();
  });

  test('a pelvis below the floor or off the floor is reset', async () => {
    const sim = await newSimulation();
    const st = snapshot(sim);
    st[L.reactorState + 1] = -0.5;
    sim.resume(st, L);
    expect(sim.step().reset).toBe('below-floor');
    const far = snapshot(sim);
    far[L.reactorState] = 50;
    sim.resume(far, L);
    expect(sim.step().reset).toBe('far-away');
    expect(Math.abs(sim.reactorBodyPosition(0)[0])).toBeLessThan(0.1); // back on the floor at the origin
    expect(sim.resetCount).toBe(2);
    sim.delete();
  });

  test('resume restores state, time and counters exactly; stepping stays deterministic', async () => {
    const a = await newSimulation();
    for (let i = 0; i < steps(0.7); i++) a.step();
    a.reset();
    for (let i = 0; i < 5; i++) a.step();
    const st = snapshot(a);
    const b = await newSimulation();
    b.resume(st, L);
    expect(b.simTime).toBe(a.simTime);
    expect(b.controlStep).toBe(a.controlStep);
    expect(b.resetCount).toBe(1);
    for (let i = 0; i < 10; i++) {
      a.step();
      b.step();
    }
    const sa = snapshot(a), sb = snapshot(b);
    const rs = (x: Float64Array) => Array.from(x.subarray(L.reactorState, L.length));
    expect(rs(sb)).toEqual(rs(sa));
    a.delete();
    b.delete();
  });

  test('model errors name the file and give MuJoCo’s reason', async () => {
    const mj = await mujoco();
    const err = (text: string) => {
      try {
        Simulation.load(mj, text, XML_FILE, s).delete();
      } catch (e) {
        expect(e).toBeInstanceOf(ModelError);
        expect((e as ModelError).file).toBe(XML_FILE);
        return (e as Error).message;
      }
      throw new Error('loaded');
    };
    expect(err(xml.slice(0, 2000))).toMatch(/^public\/models\/humanoid\.xml: .*XML parse error/);
    expect(err(xml.replace(/<position name="neck_y"[^>]*\/>/, ''))).toMatch(/no actuator "neck_y"/);
    expect(err(xml.replace(/timestep="[^"]+"/, 'timestep="0.007"'))).toMatch(/does not divide/);
  });
});
