/**
 * The actor-aware tracking policy inside the physics worker: policy.json (written
 * by training/humanx/policy/spec.py, the one description both sides read) checked
 * against the loaded model, the observation built exactly as
 * training/humanx/policy/obs.py builds it, and policy.onnx run in onnxruntime-web.
 *
 * Everything here is MuJoCo Z-up; the "heading frame" is the world turned by the
 * pelvis' yaw, origin at the pelvis (see spec.py).
 */

import * as ort from 'onnxruntime-web';
import { FileError } from '../../src/core/errors';
import type { Skeleton } from '../../src/core/skeleton';
import type { Actuators } from './simulation';

/** policy.onnx / policy.json that cannot drive this model. */
export class PolicyError extends FileError {
  constructor(file: string, problem: string) {
    super(file, problem);
    this.name = 'PolicyError';
  }
}

/** What the observation builder and the action mapping need from policy.json. */
export interface PolicySpec {
  file: string;
  obsSize: number;
  /** joints of the reactor's own state, the skeleton's joints in order */
  nJoints: number;
  /** control steps ahead at which the reference is observed (t+k), increasing */
  refOffsets: number[];
  actorWindow: number;
  /** skeleton joint index of each key joint of ŷ / y_real */
  keyJoints: Int32Array;
  actionScale: number;
  /** rad: the base's lead on the reference, kd/kp × its velocity, is capped at this (0: no lead; older policies) */
  leadMax: number;
  /** m: the observed reference is kept within this of the pelvis over the floor (0: off; spec.py's ref_leash) */
  refLeash: number;
  /** m/s: how fast that move shrinks back */
  refLeashReturn: number;
  /** skeleton joints whose mean over the floor the leash measures, body against reference (older sidecars: the pelvis) */
  refLeashAnchor: Int32Array;
  /** m: the actor windows are observed no farther than this from the pelvis over the floor (0: off; spec.py's actor_reach) */
  actorReach: number;
  /** per action (= MuJoCo actuator id): its ctrl range */
  ctrlLow: Float64Array;
  ctrlHigh: Float64Array;
  /** slices of the layout, in order */
  layout: { name: string; start: number; stop: number }[];
  /** fallen: head below this height, m (the training env's episode end; the page stands the reactor up) */
  fallHeight: number;
  /** the training record (iterations, final assist, …) for the HUD and the API */
  training: Record<string, unknown>;
}

const LAYOUT = ['root_height', 'body_pos', 'body_rot', 'body_vel', 'body_angvel', 'ref_pos', 'actor_plan', 'actor_real'];

/**
 * Reads policy.json and checks it against the skeleton and the compiled model's
 * actuators (names in MuJoCo order, kp, ctrl ranges): a policy trained on another
 * body, or on the same body with other PD gains, is refused here.
 */
export function parsePolicySpec(json: unknown, file: string, skeleton: Skeleton, actuators: Actuators, controlHz: number): PolicySpec {
  const fail = (why: string): never => {
    throw new PolicyError(file, why);
  };
  const j = json as Record<string, any>;
  if (!j || typeof j !== 'object' || !j.action || !j.observation) fail('not a policy sidecar (no "action"/"observation")');
  if (j.control_hz !== controlHz) fail(`control rate ${j.control_hz} Hz, the model runs ${controlHz} Hz`);
  const a = j.action, o = j.observation;
  const names = a.actuators as unknown[];
  const model = actuators.names;
  if (!Array.isArray(names) || names.length !== model.length || names.some((n, i) => n !== model[i]))
    fail(`actuators do not match the model's ${model.length} actuators (trained on another humanoid.xml?)`);
  // The same actions mean other torques under other gains: a policy trained before a gain change must not run.
  const near = (x: unknown, y: number) => typeof x === 'number' && Math.abs(x - y) <= 1e-6 * Math.max(1, Math.abs(y));
  const kp: unknown[] = Array.isArray(a.kp) ? a.kp : [];
  const gain = model.findIndex((_, i) => !near(kp[i], actuators.kp[i]));
  if (gain >= 0)
    fail(`PD gain kp of ${model[gain]} is ${kp[gain] ?? 'missing'} here and ${actuators.kp[gain]} in the model (trained for another humanoid.xml: retrain the policy)`);
  if (!Array.isArray(o.joints) || o.joints.join() !== skeleton.jointNames.join()) fail('joints differ from skeleton.json');
  const key = (o.actor_key_joints as string[]).map((n) => skeleton.jointNames.indexOf(n));
  if (key.some((k) => k < 0)) fail('a key joint is not in skeleton.json');
  const range = a.ctrl_range as number[][];
  if (!Array.isArray(range) || range.length !== names.length) fail('ctrl_range does not have one row per actuator');
  const bad = range.findIndex((r, i) => !Array.isArray(r) || !near(r[0], actuators.ctrlRange[i][0]) || !near(r[1], actuators.ctrlRange[i][1]));
  if (bad >= 0) fail(`ctrl_range of ${model[bad]} differs from the model's (trained for another humanoid.xml)`);
  const layout = (o.layout as { name: string; shape: number[]; start: number; stop: number }[]) ?? [];
  if (layout.map((l) => l.name).join() !== LAYOUT.join()) fail(`observation layout is not ${LAYOUT.join(', ')}`);
  const spec: PolicySpec = {
    file,
    obsSize: o.size,
    nJoints: skeleton.nJoints,
    // a sidecar from before ref_offsets (2026-12-21) has ref_frames K: t+1..t+K
    refOffsets: Array.isArray(o.ref_offsets) ? o.ref_offsets : Array.from({ length: o.ref_frames }, (_, i) => i + 1),
    actorWindow: o.actor_window,
    keyJoints: Int32Array.from(key),
    actionScale: a.scale,
    leadMax: a.lead_max ?? 0,
    refLeash: o.ref_leash?.radius ?? 0,
    refLeashReturn: o.ref_leash?.return_speed ?? 0,
    refLeashAnchor: Int32Array.from((o.ref_leash?.anchor as string[] | undefined) ?? ['pelvis'], (n) => skeleton.jointNames.indexOf(n)),
    actorReach: o.actor_reach?.radius ?? 0,
    ctrlLow: Float64Array.from(range, (r) => r[0]),
    ctrlHigh: Float64Array.from(range, (r) => r[1]),
    layout: layout.map(({ name, start, stop }) => ({ name, start, stop })),
    fallHeight: j.fall_head_fraction * j.height,
    training: j.training ?? {},
  };
  const off = spec.refOffsets;
  if (!off.length || off.some((k, i) => !Number.isInteger(k) || k < 1 || (i > 0 && k <= off[i - 1])))
    fail(`ref_offsets ${JSON.stringify(off)}: need increasing control steps >= 1`);
  const J = spec.nJoints, K = off.length, T = spec.actorWindow, nk = key.length;
  const expect = 1 + 3 * (J - 1) + 6 * J + 3 * J + 3 * J + 3 * K * J + 2 * 3 * T * nk;
  if (spec.obsSize !== expect || layout[layout.length - 1].stop !== expect)
    fail(`observation size ${spec.obsSize} does not fit ${J} joints, ${K} reference frames, ${T} × ${nk} actor joints (${expect})`);
  if (!(spec.actionScale > 0)) fail('action scale must be positive');
  if (typeof spec.leadMax !== 'number' || !(spec.leadMax >= 0)) fail('action lead_max must be a number >= 0');
  if (!(spec.refLeash >= 0) || !(spec.refLeashReturn >= 0)) fail('ref_leash radius and return_speed must be numbers >= 0');
  if (!spec.refLeashAnchor.length || spec.refLeashAnchor.some((k) => k < 0)) fail('ref_leash anchor: joints of skeleton.json, at least one');
  if (!(spec.actorReach >= 0)) fail('actor_reach radius must be a number >= 0');
  if (!(spec.fallHeight > 0)) fail('no fall line (fall_head_fraction × height)');
  return spec;
}

/** The reactor's own state and its inputs for one observation (MuJoCo frame, joints in skeleton order). */
export interface PolicyInputs {
  /** J × 3 body origins (= joint positions) */
  pos: Float64Array;
  /** J × 9 body rotation matrices, row-major (MuJoCo xmat) */
  rot: Float64Array;
  /** J × 3 linear velocity of each body origin */
  vel: Float64Array;
  /** J × 3 angular velocity */
  angvel: Float64Array;
  /** K × J × 3 reference joints at t+k, k in spec.refOffsets */
  refFuture: Float64Array;
  /** T × nKey × 3 planned actor ŷ at t-T+1..t, oldest first */
  actorPlan: Float64Array;
  /** T × nKey × 3 captured actor y_real, same frames */
  actorReal: Float64Array;
}

export function createPolicyInputs(spec: PolicySpec): PolicyInputs {
  const J = spec.nJoints, nk = spec.keyJoints.length;
  return {
    pos: new Float64Array(3 * J), rot: new Float64Array(9 * J), vel: new Float64Array(3 * J), angvel: new Float64Array(3 * J),
    refFuture: new Float64Array(spec.refOffsets.length * J * 3),
    actorPlan: new Float64Array(spec.actorWindow * nk * 3),
    actorReal: new Float64Array(spec.actorWindow * nk * 3),
  };
}

/** The observation vector (spec.obsSize floats) into `out`; obs.py's build_obs and self_features, one env. */
export function buildObservation(spec: PolicySpec, x: PolicyInputs, out: Float32Array): void {
  const J = spec.nJoints, R = x.rot;
  // heading: yaw of the pelvis body's x axis (column 0 of its rotation)
  const yaw = Math.atan2(R[3], R[0]);
  const c = Math.cos(yaw), s = Math.sin(yaw);
  const ox = x.pos[0], oy = x.pos[1], oz = x.pos[2];
  let k = 0;
  const vec = (vx: number, vy: number, vz: number): void => {
    out[k++] = c * vx + s * vy;
    out[k++] = -s * vx + c * vy;
    out[k++] = vz;
  };
  const points = (p: Float64Array, mx = 0, my = 0): void => {
    for (let i = 0; i < p.length; i += 3) vec(p[i] - ox - mx, p[i + 1] - oy - my, p[i + 2] - oz);
  };
  out[k++] = oz;
  for (let j = 1; j < J; j++) vec(x.pos[3 * j] - ox, x.pos[3 * j + 1] - oy, x.pos[3 * j + 2] - oz);
  for (let j = 0; j < J; j++) {
    const m = 9 * j;
    vec(R[m], R[m + 3], R[m + 6]); // column 0
    vec(R[m + 1], R[m + 4], R[m + 7]); // column 1
  }
  for (let j = 0; j < J; j++) vec(x.vel[3 * j], x.vel[3 * j + 1], x.vel[3 * j + 2]);
  for (let j = 0; j < J; j++) vec(x.angvel[3 * j], x.angvel[3 * j + 1], x.angvel[3 * j + 2]);
  points(x.refFuture);
  const [mx, my] = reachMove(spec, x.actorReal, ox, oy);
  points(x.actorPlan, mx, my);
  points(x.actorReal, mx, my);
  if (k !== spec.obsSize) throw new Error(`observation has ${k} floats, policy.json says ${spec.obsSize}`);
}

/**
 * spec.actorReach (obs.py's within_reach): the floor move of both actor windows that brings y_real's newest key-joint
 * centroid to within actorReach of the pelvis (ox, oy); [0, 0] within it or when off.
 */
function reachMove(spec: PolicySpec, real: Float64Array, ox: number, oy: number): [number, number] {
  const nk = spec.keyJoints.length, last = real.length - 3 * nk;
  if (!spec.actorReach || nk === 0) return [0, 0];
  let dx = 0, dy = 0;
  for (let i = 0; i < nk; i++) {
    dx += real[last + 3 * i] / nk;
    dy += real[last + 3 * i + 1] / nk;
  }
  dx -= ox;
  dy -= oy;
  const k = 1 - spec.actorReach / Math.max(Math.hypot(dx, dy), spec.actorReach);
  return [k * dx, k * dy];
}

/** policy.onnx in onnxruntime-web (WASM, one thread: it is a small MLP run 30 times a second). */
export class Policy {
  private constructor(readonly spec: PolicySpec, private readonly session: ort.InferenceSession, private readonly input: string) {}

  static async load(model: Uint8Array, modelFile: string, spec: PolicySpec): Promise<Policy> {
    let session: ort.InferenceSession;
    try {
      ort.env.wasm.numThreads = 1;
      session = await ort.InferenceSession.create(model, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
    } catch (e) {
      throw new PolicyError(modelFile, `onnxruntime could not load it (${(e as Error).message ?? e})`);
    }
    const p = new Policy(spec, session, session.inputNames[0]);
    try {
      const a = await p.act(new Float32Array(spec.obsSize));
      if (a.length !== spec.ctrlLow.length) throw new Error(`${a.length} actions for ${spec.ctrlLow.length} actuators`);
    } catch (e) {
      await session.release();
      throw new PolicyError(modelFile, `does not run on a ${spec.obsSize}-float observation (${(e as Error).message ?? e})`);
    }
    return p;
  }

  /** The same session under the full spec (a standby makes the session before it can check the spec). */
  withSpec(spec: PolicySpec): Policy {
    return new Policy(spec, this.session, this.input);
  }

  /** Mean actions (deterministic) for one observation. */
  async act(obs: Float32Array): Promise<Float32Array> {
    const feeds = { [this.input]: new ort.Tensor('float32', obs, [1, obs.length]) };
    const out = await this.session.run(feeds);
    const t = out[this.session.outputNames[0]];
    const a = Float32Array.from(t.data as Float32Array);
    t.dispose();
    return a;
  }

  async release(): Promise<void> {
    await this.session.release();
  }
}
