/** The physics core on the real MuJoCo WASM: standing, contact, reference tracking, faults. */
import { describe, expect, test } from 'vitest';
import { readFileSync } from 'node:fs';
import { POSE, SCALAR, referenceFrameSize, stateLayout } from '../../src/core/protocol';
import { ModelError, Simulation } from '../../workers/physics/simulation';
import { toMujoco, quatToMujoco } from '../../src/core/axes';
import { PoseIk } from '../../src/planner/ik';
import { parseClipText } from '../../src/playback/clip';
import { XML_FILE, mujoco, newSimulation, skeleton as s, xml } from './mujoco';

const L = stateLayout(s.nBodies, s.nJoints, s.nHinges);
const J = (name: string) => s.jointNames.indexOf(name);
const HEAD = J('head');
/** m: a head above this is standing (1.3 m of a 1.7 m body) */
const UPRIGHT = (1.3 / 1.7) * s.height;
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

  test('with root assist the reactor stands for 10 s on the idle reference, and without', async () => {
    const sim = await newSimulation();
    let minHead = Infinity, maxForce = 0, maxTorque = 0;
    for (let i = 0; i < steps(10); i++) {
      expect(sim.step().reset).toBeUndefined();
      minHead = Math.min(minHead, sim.reactorBodyPosition(HEAD)[1]);
      maxForce = Math.max(maxForce, sim.assistForce);
      if (i >= steps(1)) maxTorque = Math.max(maxTorque, sim.assistTorque);
    }
    console.log(`standing: assist up to ${maxForce.toFixed(1)} N, ${maxTorque.toFixed(1)} N·m after the first second`);
    // a body standing still needs little help: a damper on the light pelvis's own velocity chattered at the 250 N·m cap
    expect(maxTorque).toBeLessThan(0.1 * sim.settings.assistMaxTorque);
    expect(minHead).toBeGreaterThan(UPRIGHT);
    expect(sim.contactsReactorFloor).toBeGreaterThan(0);
    expect(sim.contactsReactorActor).toBe(0); // the actor starts 1.5 m away
    expect(sim.reactorActorContacts()).toEqual({});
    expect(maxForce).toBeLessThanOrEqual(sim.settings.assistMaxForce);
    expect(sim.simTime).toBeCloseTo(10, 6);
    sim.delete();

    // the legs' PD gains carry standing (they fell within 10 s before the gains doubled); a push does not (next test)
    const free = await newSimulation();
    free.setSettings({ assist: 0 });
    let freeHead = Infinity;
    for (let i = 0; i < steps(10); i++) {
      expect(free.step().reset).toBeUndefined();
      freeHead = Math.min(freeHead, free.reactorBodyPosition(HEAD)[1]);
    }
    expect(free.assistForce).toBe(0);
    expect(freeHead).toBeGreaterThan(UPRIGHT);
    free.delete();
  });

  test('the actor walking into the reactor makes contact and pushes it back; the assist stays within its cap and keeps it up', async () => {
    const sim = await newSimulation();
    sim.setSettings({ assistMaxForce: 300 });
    for (let i = 0; i < steps(1); i++) sim.step();
    const before = snapshot(sim);
    const actor0 = before.slice(L.actorBodies, L.actorBodies + s.nBodies * POSE);
    const p0 = sim.reactorBodyPosition(0);
    const gap = actor0[2] - p0[2]; // actor pelvis in front of the reactor (+Z)
    expect(gap).toBeGreaterThan(1);
    const pose = actor0.slice();
    const walkIn = (i: number) => {
      const dz = Math.min(1, i / steps(1.5)) * (gap - 0.1);
      for (let b = 0; b < s.nBodies; b++) pose[POSE * b + 2] = actor0[POSE * b + 2] - dz;
      return pose;
    };
    let contacts = 0, maxForce = 0, minHead = Infinity, pairs: Record<string, number> = {};
    for (let i = 0; i < steps(3); i++) {
      sim.setActor(walkIn(i));
      expect(sim.step().reset).toBeUndefined();
      if (sim.contactsReactorActor > contacts) pairs = sim.reactorActorContacts();
      contacts = Math.max(contacts, sim.contactsReactorActor);
      maxForce = Math.max(maxForce, sim.assistForce);
      minHead = Math.min(minHead, sim.reactorBodyPosition(HEAD)[1]);
    }
    expect(minHead).toBeGreaterThan(UPRIGHT);
    const p1 = sim.reactorBodyPosition(0);
    expect(contacts).toBeGreaterThan(0);
    // the same contacts by name, the reactor's geom first, each as deep as its deepest contact
    const named = Object.entries(pairs);
    expect(named.length).toBeGreaterThan(0);
    expect(named.length).toBeLessThanOrEqual(contacts);
    for (const [pair, depth] of named) {
      expect(pair).toMatch(/^(?!actor_)\w+~actor_\w+$/);
      expect(depth).toBeLessThanOrEqual(0);
    }
    expect(p0[2] - p1[2]).toBeGreaterThan(0.05); // pushed backward (−Z), more than a few cm
    expect(maxForce).toBeLessThanOrEqual(300 + 1e-9);
    // the mocap bodies went where they were told (Y-up in, Y-up out)
    const after = snapshot(sim);
    expect(after[L.actorBodies + 2]).toBeCloseTo(pose[2], 9);
    expect(after[L.actorJoints + 2]).toBeCloseTo(pose[2], 9);
    sim.delete();

    // without assist the same walk-in knocks the reactor down (head 0.1 m: measured 2026-12-18)
    const free = await newSimulation();
    free.setSettings({ assist: 0 });
    let head = Infinity;
    for (let i = 0; i < steps(1); i++) free.step();
    for (let i = 0; i < steps(6); i++) {
      free.setActor(walkIn(i));
      free.step();
      head = Math.min(head, free.reactorBodyPosition(HEAD)[1]);
    }
    expect(head).toBeLessThan(1.0);
    free.delete();
  });

  test('tracks a queued reference (arm up), then returns to the idle reference', async () => {
    const sim = await newSimulation();
    for (let i = 0; i < steps(0.5); i++) sim.step();
    const size = referenceFrameSize(s.nHinges), n = steps(2);
    const frames = new Float64Array(n * size);
    const p0 = sim.reactorBodyPosition(0);
    const shoulder = 3 * (J('left_shoulder') - 1);
    for (let f = 0; f < n; f++) {
      const o = f * size;
      frames.set([p0[0], s.rest[1], p0[2], 1, 0, 0, 0], o);
      frames.set(s.defaultPose, o + 7);
      frames[o + 7 + shoulder + 2] = 0; // left arm straight out (T-pose) instead of down
    }
    sim.setReference(frames, undefined, true);
    expect(sim.queuedFrames()).toBe(n);
    for (let i = 0; i < steps(1.5); i++) sim.step();
    expect(sim.queuedFrames()).toBeGreaterThan(0);
    expect(sim.queuedFrames()).toBeLessThan(n);
    const wrist = sim.reactorBodyPosition(J('left_wrist')), sh = sim.reactorBodyPosition(J('left_shoulder'));
    // horizontal: the PD targets carry the arm's weight (without that it sagged 7 cm)
    expect(Math.abs(wrist[1] - sh[1])).toBeLessThan(0.02);
    for (let i = 0; i < steps(1.5); i++) sim.step();
    expect(sim.queuedFrames()).toBe(0);
    const wrist2 = sim.reactorBodyPosition(J('left_wrist')), sh2 = sim.reactorBodyPosition(J('left_shoulder'));
    expect(sh2[1] - wrist2[1]).toBeGreaterThan(0.3); // back to arms down
    expect(sim.resetCount).toBe(0);
    sim.delete();
  });

  test('PD + assist walks a stepping reference on its feet, without braking (the bundled handshake clip\'s reactor: 1.6 m through the page\'s IK); reset keeps or restores the place', async () => {
    const file = 'public/clips/handshake.json';
    const clip = parseClipText(readFileSync(file, 'utf8'), file, s);
    const size = referenceFrameSize(s.nHinges), J3 = 3 * s.nJoints, ik = new PoseIk(s);
    const frames = new Float64Array(clip.frames * size);
    for (let t = 0; t < clip.frames; t++) ik.solve(clip.reactor!, t * J3, frames, t * size);
    const sim = await newSimulation();
    const p0 = sim.reactorBodyPosition(0), foot0 = sim.reactorBodyPosition(J('left_foot'));
    // the actor out of the way; the reactor starting on the reference's first frame, at rest
    const actor = snapshot(sim).slice(L.actorBodies, L.actorBodies + s.nBodies * POSE);
    for (let b = 0; b < s.nBodies; b++) actor[POSE * b] += 20;
    sim.setActor(actor);
    const qpos = new Float64Array(7 + s.nHinges), hinge = sim.hingeQposAddresses();
    toMujoco(frames, 0, qpos, 0);
    quatToMujoco(frames, 3, qpos, 3);
    for (let k = 0; k < s.nHinges; k++) qpos[hinge[k]] = frames[7 + k];
    sim.loadMujocoState(qpos, new Float64Array(6 + s.nHinges));
    sim.setReference(frames, sim.simTime, true);
    const standHead = s.rest[3 * HEAD + 1];
    let minHead = Infinity, lag = 0;
    for (let t = 1; t < clip.frames; t++) {
      expect(sim.step().reset).toBeUndefined();
      minHead = Math.min(minHead, sim.reactorBodyPosition(HEAD)[1]);
      // how far the pelvis trails the reference along its walking direction, while it walks
      const p = sim.reactorBodyPosition(0), r = frames.subarray(t * size), r0 = frames.subarray((t - 1) * size);
      const vx = r[0] - r0[0], vz = r[2] - r0[2], v = Math.hypot(vx, vz);
      if (v * s.fps > 0.2) lag = Math.max(lag, ((r[0] - p[0]) * vx + (r[2] - p[2]) * vz) / v);
    }
    const end = frames.subarray((clip.frames - 1) * size), pelvis = sim.reactorBodyPosition(0);
    const ankles = ['left_ankle', 'right_ankle'].map((n) => sim.reactorBodyPosition(J(n))[1]);
    console.log(`walk: lowest head ${(minHead / standHead).toFixed(2)} × standing, pelvis at most ${lag.toFixed(3)} m behind; at the end ${Math.hypot(pelvis[0] - end[0], pelvis[2] - end[2]).toFixed(3)} m from the reference's, ankles ${ankles.map((a) => a.toFixed(3))} m high`);
    expect(minHead).toBeGreaterThan(0.9 * standHead);
    // the assist's damper pulls toward the reference's velocity: one toward rest braked the walk 0.27 m behind
    expect(lag).toBeLessThan(0.1);
    expect(Math.hypot(pelvis[0] - end[0], pelvis[2] - end[2])).toBeLessThan(0.15);
    // both feet flat (they ended on their toes, ankles 0.2 m up, before the PD led a moving reference)
    for (const a of ankles) expect(a).toBeLessThan(0.1);
    expect(sim.resetCount).toBe(0);
    // reset where it is: it stays where it walked; reset home: back where it started, facing the same way
    sim.reset();
    const here = sim.reactorBodyPosition(0);
    expect(Math.hypot(here[0] - pelvis[0], here[2] - pelvis[2])).toBeLessThan(0.05);
    sim.reset('request', true);
    const home = sim.reactorBodyPosition(0), foot = sim.reactorBodyPosition(J('left_foot'));
    expect(Math.hypot(home[0] - p0[0], home[2] - p0[2])).toBeLessThan(0.05);
    // the same heading: the left foot sits where it sat relative to the pelvis
    expect(Math.hypot(foot[0] - home[0] - (foot0[0] - p0[0]), foot[2] - home[2] - (foot0[2] - p0[2]))).toBeLessThan(0.05);
    expect(sim.resetCount).toBe(2);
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

  test('resume restores state, time and counters exactly; stepping goes on as before', async () => {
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
    // Not bit-exact: the assist reads MuJoCo's whole-body velocities, which mj_step leaves one
    // substep old and resume computes afresh (3e-7 apart after 10 steps; losing the velocities: ~1).
    const ra = rs(sa), rb = rs(sb);
    expect(Math.max(...ra.map((x, i) => Math.abs(x - rb[i])))).toBeLessThan(1e-5);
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
