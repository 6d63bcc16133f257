// The tracking policy in the page computes what training computed: from the same MuJoCo state,
// reference frames and actor window, the physics worker's observation (workers/physics/policy.ts
// over MuJoCo WASM, reference joints through its scratch-data kinematics) equals
// TrackingEnv.observe, policy.onnx in onnxruntime-web answers the same actions as native
// onnxruntime, and the actions make the same PD targets. Fixture: python scripts/make-policy-fixture.py (rerun after every policy export).
import { createHash } from 'node:crypto';
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { afterAll, beforeAll, describe, expect, test } from 'vitest';
import { fromMujoco, quatFromMujoco } from '../../src/core/axes';
import { Policy, PolicyError, buildObservation, parsePolicySpec, type PolicySpec } from '../../workers/physics/policy';
import type { Simulation } from '../../workers/physics/simulation';
import { MODELS, newSimulation, skeleton } from './mujoco';

const model = new Uint8Array(readFileSync(MODELS + 'policy.onnx'));
const sidecarJson = JSON.parse(readFileSync(MODELS + 'policy.json', 'utf8'));
const fx = JSON.parse(readFileSync(resolve(__dirname, 'policy-parity.fixture.json'), 'utf8'));
const maxDiff = (a: ArrayLike<number>, b: ArrayLike<number>) => {
  expect(a.length).toBe(b.length);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
};

let sim: Simulation, spec: PolicySpec, policy: Policy;
beforeAll(async () => {
  sim = await newSimulation();
  spec = parsePolicySpec(sidecarJson, 'policy.json', skeleton, sim.actuators(), skeleton.fps);
  policy = await Policy.load(model, 'policy.onnx', spec);
  sim.attachPolicy(spec);
});
afterAll(async () => {
  await policy?.release();
  sim?.delete();
});

/** A fixture state in the simulation: its qpos/qvel, and its next K reference qpos as Y-up reference frames. */
function load(st: { qpos: number[]; qvel: number[]; ref_qpos: number[][] }): void {
  sim.loadMujocoState(st.qpos, st.qvel);
  const r: number = fx.root_qpos, size = 7 + skeleton.nHinges;
  const hinge = sim.hingeQposAddresses();
  const frames = new Float64Array(st.ref_qpos.length * size);
  st.ref_qpos.forEach((q, k) => {
    fromMujoco(q, r, frames, k * size);
    quatFromMujoco(q, r + 3, frames, k * size + 3);
    hinge.forEach((a, i) => (frames[k * size + 7 + i] = q[a]));
  });
  sim.setReference(frames, sim.simTime + sim.controlDt, true);
}

/**
 * 30 frames of fixture state 0's first reference posture standing still, its pelvis dx m along MuJoCo x from the
 * state's body (the same y): a reference for the leash tests, to be set with its first frame now.
 */
function standing(dx: number): Float64Array {
  const st = fx.states[0], r: number = fx.root_qpos, size = 7 + skeleton.nHinges, hinge = sim.hingeQposAddresses();
  const q = st.ref_qpos[0].map((v: number, i: number) => (i === r ? st.qpos[r] + dx : i === r + 1 ? st.qpos[r + 1] : v));
  const frames = new Float64Array(30 * size);
  for (let k = 0; k < 30; k++) {
    fromMujoco(q, r, frames, k * size);
    quatFromMujoco(q, r + 3, frames, k * size + 3);
    hinge.forEach((a, i) => (frames[k * size + 7 + i] = q[a]));
  }
  return frames;
}

describe('policy observation and actions = training', () => {
  test('the fixture was made from this policy', () => {
    const sha = createHash('sha256').update(model).digest('hex');
    expect(sha, 'fixture is stale: run python scripts/make-policy-fixture.py').toBe(fx.policy_sha256);
  });

  test.each([0, 1, 2])('state %i: observation and actions match', async (i) => {
    const st = fx.states[i];
    load(st);
    expect(sim.beginStep()).toBeUndefined();
    const x = sim.policyInputs()!;
    x.actorReal.set(st.actor_real.flat(2));
    x.actorPlan.set(st.actor_plan.flat(2));
    const obs = new Float32Array(spec.obsSize);
    buildObservation(spec, x, obs);
    expect(maxDiff(obs, st.obs)).toBeLessThan(1e-4);
    const a = await policy.act(obs);
    expect(maxDiff(a, st.actions)).toBeLessThan(1e-4);
    // the PD targets those actions make: residuals on the reference's next angles, led by its velocity
    const ctrl = new Float64Array(a.length), unled = new Float64Array(a.length);
    sim.policyControls(st.actions, ctrl);
    expect(maxDiff(ctrl, st.ctrl)).toBeLessThan(1e-9);
    const cap = spec.leadMax;
    spec.leadMax = 0;
    sim.policyControls(st.actions, unled);
    spec.leadMax = cap;
    if (fx.lead_max > 0) expect(maxDiff(ctrl, unled), 'the lead moves some target').toBeGreaterThan(1e-3);
    // a different state gives a different observation: the comparison above can fail
    expect(maxDiff(obs, fx.states[(i + 1) % 3].obs)).toBeGreaterThan(0.05);
  });

  test('an actor beyond the reach is observed at its edge, as in training', () => {
    const far = fx.far_actor, st = fx.states[far.state];
    load(st);
    sim.beginStep();
    const x = sim.policyInputs()!;
    const moved = (w: number[][][]) => Float64Array.from(w.flat(2), (v, i) => v + far.away[i % 3]);
    x.actorReal.set(moved(st.actor_real));
    x.actorPlan.set(moved(st.actor_plan));
    const obs = new Float32Array(spec.obsSize), unreached = new Float32Array(spec.obsSize);
    buildObservation({ ...spec, actorReach: far.radius }, x, obs);
    expect(maxDiff(obs, far.obs)).toBeLessThan(1e-4);
    buildObservation({ ...spec, actorReach: 0 }, x, unreached);
    expect(maxDiff(unreached, far.obs), 'without the reach the actor is seen ~20 m off').toBeGreaterThan(10);
    const bad = structuredClone(sidecarJson);
    bad.observation.actor_reach = { radius: -1 };
    expect(() => parsePolicySpec(bad, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(/actor_reach/);
  });

  test('the actor window follows the actor the physics is given', () => {
    const poses = new Float64Array(skeleton.nBodies * 7);
    for (let b = 0; b < skeleton.nBodies; b++) {
      poses.set([0.1 * b, 1, 2 + 0.01 * b], 7 * b);
      poses[7 * b + 3] = 1;
    }
    sim.setActor(poses);
    sim.beginStep();
    const real = sim.policyInputs()!.actorReal, nk = spec.keyJoints.length, last = (spec.actorWindow - 1) * nk * 3;
    const k = spec.keyJoints[1];
    // MuJoCo (x, y, z) = Y-up (z, x, y)
    expect([real[last + 3], real[last + 4], real[last + 5]]).toEqual([2 + 0.01 * k, 0.1 * k, 1]);
  });

  test('a policy for another body is refused, naming the file', () => {
    const other = structuredClone(sidecarJson);
    other.action.actuators = other.action.actuators.slice(1);
    expect(() => parsePolicySpec(other, 'models/policy.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(PolicyError);
    expect(() => parsePolicySpec({ ...sidecarJson, control_hz: 60 }, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(/60 Hz/);
  });

  test('a policy trained under other PD gains or ctrl ranges is refused, naming the actuator', () => {
    const softer = structuredClone(sidecarJson);
    softer.action.kp[3] /= 2;
    const name = sidecarJson.action.actuators[3];
    expect(() => parsePolicySpec(softer, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(new RegExp(`kp of ${name}`));
    const narrower = structuredClone(sidecarJson);
    narrower.action.ctrl_range[5][1] -= 0.1;
    expect(() => parsePolicySpec(narrower, 'p.json', skeleton, sim.actuators(), skeleton.fps))
      .toThrow(new RegExp(`ctrl_range of ${sidecarJson.action.actuators[5]}`));
  });

  test('the reference is observed at the sidecar\'s offsets, the last frame held past its end', () => {
    // a reference walking +0.1 m along MuJoCo x per frame, frame 0 at the next control step (t+1)
    const st = fx.states[0], q0: number[] = st.ref_qpos[0];
    const walk = Array.from({ length: 12 }, (_, f) => q0.map((v, i) => (i === fx.root_qpos ? v + 0.1 * f : v)));
    const sparse = { ...spec, refOffsets: [2, 5, 30] };
    sim.attachPolicy(sparse);
    try {
      load({ ...st, ref_qpos: walk });
      sim.beginStep();
      const ref = sim.policyInputs()!.refFuture, J3 = spec.nJoints * 3;
      expect(ref.length).toBe(3 * J3);
      expect(ref[J3] - ref[0]).toBeCloseTo(0.3, 6); // pelvis x at t+5 minus at t+2
      expect(ref[2 * J3] - ref[0]).toBeCloseTo(0.1 * (11 - 1), 6); // t+30: the last frame (t+12)
    } finally {
      sim.attachPolicy(spec);
    }
    const bad = structuredClone(sidecarJson);
    bad.observation.ref_offsets = [3, 2, 1];
    expect(() => parsePolicySpec(bad, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(/ref_offsets \[3,2,1\]/);
  });

  test('the leash keeps the observed reference within its radius of the body, and lets it go back', () => {
    // a still reference 0.2 m along MuJoCo x from the body, its first frame now
    const st = fx.states[0], r: number = fx.root_qpos;
    const still = standing(0.2);
    const gap = (leash: number, back: number, steps: number) => {
      sim.attachPolicy({ ...spec, refLeash: leash, refLeashReturn: back });
      sim.loadMujocoState(st.qpos, st.qvel);
      sim.setReference(still, sim.simTime, true);
      let x = sim.policyInputs()!;
      for (let n = 0; n < steps; n++) {
        if (n > 0) sim.loadMujocoState(st.qpos.map((v: number, i: number) => (i === r ? v + 0.02 * n : v)), st.qvel);
        sim.beginStep();
        x = sim.policyInputs()!;
      }
      return Math.hypot(x.refFuture[0] - x.pos[0], x.refFuture[1] - x.pos[1]);
    };
    try {
      expect(gap(0, 0, 1)).toBeCloseTo(0.2, 6);
      expect(gap(0.03, 0, 1)).toBeCloseTo(0.03, 6);
      // the body steps 2 cm towards the reference: 1 cm from the leashed one, which goes back 1 cm a step at 0.3 m/s
      expect(gap(0.03, 0, 2)).toBeCloseTo(0.01, 6);
      expect(gap(0.03, 0.3, 2)).toBeCloseTo(0.02, 6);
      // then the plan itself comes to the body (the planner follows a displaced body): the shift goes with it,
      // and does not carry the reference 3 cm past the body
      gap(0.03, 0, 1);
      sim.setReference(standing(0), sim.simTime, true);
      sim.beginStep();
      const x = sim.policyInputs()!;
      for (let n = 0; n < spec.refOffsets.length; n++) {
        const o = n * skeleton.nJoints * 3;
        expect(Math.hypot(x.refFuture[o] - x.pos[0], x.refFuture[o + 1] - x.pos[1])).toBeCloseTo(0, 6);
      }
    } finally {
      sim.attachPolicy(spec);
    }
    const bad = structuredClone(sidecarJson);
    bad.observation.ref_leash = { radius: -0.1, return_speed: 0 };
    expect(() => parsePolicySpec(bad, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(/ref_leash/);
  });

  test('the leash measures the mean of its anchor joints, body against reference (the ankles: a lean moves nothing)', () => {
    // the fixture's reference posture (not the body's), still, its pelvis 0.2 m along MuJoCo x from the body's
    const st = fx.states[0], still = standing(0.2);
    const ankles = ['left_ankle', 'right_ankle'].map((n) => skeleton.jointNames.indexOf(n));
    const gapAt = (x: ReturnType<typeof sim.policyInputs> & object, joints: number[]) => {
      let dx = 0, dy = 0;
      for (const j of joints) {
        dx += (x.refFuture[3 * j] - x.pos[3 * j]) / joints.length;
        dy += (x.refFuture[3 * j + 1] - x.pos[3 * j + 1]) / joints.length;
      }
      return Math.hypot(dx, dy);
    };
    const leashed = (anchor: number[]) => {
      sim.attachPolicy({ ...spec, refLeash: 0.03, refLeashReturn: 0, refLeashAnchor: Int32Array.from(anchor) });
      sim.loadMujocoState(st.qpos, st.qvel);
      sim.setReference(still, sim.simTime, true);
      sim.beginStep();
      return sim.policyInputs()!;
    };
    try {
      const byPelvis = leashed([0]), byAnkles = leashed(ankles);
      expect(gapAt(byPelvis, [0])).toBeCloseTo(0.03, 6);
      expect(gapAt(byAnkles, ankles)).toBeCloseTo(0.03, 6);
      // the two postures differ, so the two anchors leash the reference to different places
      expect(Math.abs(gapAt(byAnkles, [0]) - 0.03), 'the ankle anchor is not the pelvis').toBeGreaterThan(0.005);
    } finally {
      sim.attachPolicy(spec);
    }
    const bad = structuredClone(sidecarJson);
    bad.observation.ref_leash = { radius: 0.03, return_speed: 0, anchor: ['left_toe'] };
    expect(() => parsePolicySpec(bad, 'p.json', skeleton, sim.actuators(), skeleton.fps)).toThrow(/anchor/);
  });

  test('garbage instead of policy.onnx is a PolicyError', async () => {
    await expect(Policy.load(new Uint8Array([1, 2, 3, 4]), 'models/policy.onnx', spec)).rejects.toThrow(PolicyError);
  });
});

describe('the planned actor ŷ', () => {
  test('the plan covering the present is the policy\'s ŷ; without one, ŷ = y_real', () => {
    const J = skeleton.nJoints, nk = spec.keyJoints.length, last = (spec.actorWindow - 1) * nk * 3;
    const plan = new Float64Array(10 * J * 3);
    for (let f = 0; f < 10; f++) for (let j = 0; j < J; j++) plan.set([f, 1 + 0.01 * j, 2], (f * J + j) * 3);
    // frame 0 one second ahead: not yet covering the present
    sim.setActorPlan(plan, sim.simTime + 1);
    sim.beginStep();
    let x = sim.policyInputs()!;
    expect(Array.from(x.actorPlan.subarray(last))).toEqual(Array.from(x.actorReal.subarray(last)));
    // frame 0 2.5 frames before the next step's start: there ŷ = frame 2.5, interpolated
    sim.setActorPlan(plan, sim.simTime + sim.controlDt - 2.5 / skeleton.fps);
    sim.finishStep(null);
    sim.beginStep();
    x = sim.policyInputs()!;
    const k = spec.keyJoints[2];
    expect(x.actorPlan[last + 6]).toBeCloseTo(2, 9); // MuJoCo x = Y-up z
    expect(x.actorPlan[last + 7]).toBeCloseTo(2.5, 6); // MuJoCo y = Y-up x = the frame number
    expect(x.actorPlan[last + 8]).toBeCloseTo(1 + 0.01 * k, 9);
  });
});
