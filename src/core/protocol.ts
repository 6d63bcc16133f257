/**
 * The message protocol between the main thread and the physics worker, and the
 * layout of the two SharedArrayBuffers they share. Poses never cross threads as
 * JSON: the worker publishes its state into `state` shared memory after every
 * control step, the main thread writes the actor's pose into `input` shared
 * memory every frame. Messages carry only commands and rare events.
 *
 * All poses are Y-up world (person faces +Z, left is +X), metres; quaternions
 * are (w, x, y, z). The worker converts to MuJoCo Z-up in `src/core/axes.ts`.
 *
 * Torn frames: each shared buffer starts with an Int32 header whose SEQ slot is
 * a sequence counter (a seqlock). The writer makes SEQ odd, writes the payload,
 * then makes SEQ even again; a reader copies the payload and accepts it only if
 * SEQ was the same even number before and after the copy.
 */

import type { Skeleton } from './skeleton';

/** Bumped whenever the layout or the messages change incompatibly. */
export const PROTOCOL_VERSION = 2;

/* ------------------------------------------------------------------ layout */

/** Int32 header slots, shared by both buffers. */
export const HEADER = {
  /** seqlock counter: odd while a write is in progress. */
  SEQ: 0,
  /** PROTOCOL_VERSION, written by whoever creates the buffer. */
  VERSION: 1,
  /** Incremented by the worker on every loop tick, paused or not: liveness. */
  HEARTBEAT: 2,
  /** Number of completed writes (state: control steps published; input: actor frames). */
  WRITES: 3,
} as const;
/** Header size in bytes; a multiple of 8 so the Float64 payload is aligned. */
export const HEADER_BYTES = 16;

/** Scalar slots at the start of the state payload (Float64 indices). */
export const SCALAR = {
  /** simulated time of the published state, s */
  SIM_TIME: 0,
  /** wall-clock ms the worker spent in the last control step (all substeps + control) */
  PHYSICS_MS: 1,
  /** magnitude of the root-assist force applied in the last control step, N */
  ASSIST_FORCE: 2,
  /** magnitude of the root-assist torque applied in the last control step, N·m */
  ASSIST_TORQUE: 3,
  /** how many times the reactor was reset for a fault (NaN, explosion, …) or on request */
  RESET_COUNT: 4,
  /** contacts between a reactor geom and an actor geom, after the last substep */
  CONTACTS_REACTOR_ACTOR: 5,
  /** contacts between a reactor geom and the floor, after the last substep */
  CONTACTS_REACTOR_FLOOR: 6,
  /** control steps simulated since init (restored across worker restarts) */
  CONTROL_STEP: 7,
  /** reference frames still queued ahead of sim time (0: holding the idle reference) */
  QUEUED_FRAMES: 8,
  /** 1 while paused */
  PAUSED: 9,
  /** 1 when the last control step was driven by the tracking policy (no assist), 0 for PD + assist */
  TRACKER: 10,
  /** wall ms of the policy's observation + inference in the last control step (0 without it) */
  POLICY_MS: 11,
} as const;
export const N_SCALARS = 12;

/** Floats per body pose: position xyz + quaternion wxyz. */
export const POSE = 7;
/** Floats per reference frame / in the reactor's generalized position: root pos 3 + root quat 4 + hinges. */
export const referenceFrameSize = (nHinges: number): number => 7 + nHinges;
/**
 * The reactor's full state, enough to restore it after a worker restart:
 * root pos (3), root quat (4), hinge angles (nHinges, skeleton order, x,y,z per joint),
 * root linear velocity (3, world), root angular velocity (3, pelvis-local frame),
 * hinge velocities (nHinges). All expressed in Y-up.
 */
export const reactorStateSize = (nHinges: number): number => 7 + nHinges + 6 + nHinges;

/** Float64 offsets of each field inside the state payload. Derived from counts only. */
export interface StateLayout {
  nBodies: number;
  nJoints: number;
  nHinges: number;
  /** N_SCALARS scalars, see SCALAR */
  scalars: number;
  /** nBodies × POSE, reactor bodies in skeleton order (joints, then hands) */
  reactorBodies: number;
  /** nBodies × POSE, actor mocap bodies, same order */
  actorBodies: number;
  /** nJoints × 3, reactor joint positions */
  reactorJoints: number;
  /** nJoints × 3, actor joint positions */
  actorJoints: number;
  /** reactorStateSize(nHinges) floats, see reactorStateSize */
  reactorState: number;
  /** total Float64 count of the payload */
  length: number;
  /** total bytes of the SharedArrayBuffer (header + payload) */
  bytes: number;
}

export function stateLayout(nBodies: number, nJoints: number, nHinges: number): StateLayout {
  let o = 0;
  const take = (n: number): number => {
    const at = o;
    o += n;
    return at;
  };
  const scalars = take(N_SCALARS);
  const reactorBodies = take(nBodies * POSE);
  const actorBodies = take(nBodies * POSE);
  const reactorJoints = take(nJoints * 3);
  const actorJoints = take(nJoints * 3);
  const reactorState = take(reactorStateSize(nHinges));
  return {
    nBodies, nJoints, nHinges, scalars, reactorBodies, actorBodies, reactorJoints, actorJoints, reactorState,
    length: o, bytes: HEADER_BYTES + o * 8,
  };
}

export const layoutForSkeleton = (s: Skeleton): StateLayout => stateLayout(s.nBodies, s.nJoints, s.nHinges);

/** The input buffer: the actor's body poses, nBodies × POSE floats after the header. */
export const inputBytes = (nBodies: number): number => HEADER_BYTES + nBodies * POSE * 8;

/* -------------------------------------------------------------- seqlock IO */

/** One shared buffer seen as header + Float64 payload. */
export interface SharedView {
  header: Int32Array;
  data: Float64Array;
}

export function sharedView(buf: SharedArrayBuffer | ArrayBuffer, floats: number): SharedView {
  return { header: new Int32Array(buf, 0, HEADER_BYTES / 4), data: new Float64Array(buf, HEADER_BYTES, floats) };
}

/** Creates a zeroed shared buffer with the version stamped in. */
export function createShared(bytes: number): SharedArrayBuffer {
  const buf = new SharedArrayBuffer(bytes);
  Atomics.store(new Int32Array(buf, 0, HEADER_BYTES / 4), HEADER.VERSION, PROTOCOL_VERSION);
  return buf;
}

/** Writer side: call `write` with the payload while SEQ is odd. Single writer per buffer. */
export function seqWrite(v: SharedView, write: (data: Float64Array) => void): void {
  const s = Atomics.load(v.header, HEADER.SEQ);
  Atomics.store(v.header, HEADER.SEQ, (s + 1) | 0);
  try {
    write(v.data);
  } finally {
    Atomics.store(v.header, HEADER.SEQ, (s + 2) | 0);
    Atomics.add(v.header, HEADER.WRITES, 1);
  }
}

/**
 * Reader side: copies `src.data[offset, offset+out.length)` into `out` and
 * returns the sequence number of the consistent copy, or -1 when the writer
 * kept interrupting (the caller keeps its previous copy) or nothing was written yet.
 */
export function seqRead(v: SharedView, out: Float64Array, offset = 0, tries = 8): number {
  for (let i = 0; i < tries; i++) {
    const before = Atomics.load(v.header, HEADER.SEQ);
    if (before & 1) continue;
    out.set(v.data.subarray(offset, offset + out.length));
    if (Atomics.load(v.header, HEADER.SEQ) === before) return before === 0 ? -1 : before;
  }
  return -1;
}

/* ------------------------------------------------------------ state object */

/** A decoded copy of one published state. Arrays are views into `raw`. */
export interface PhysicsState {
  /** seqlock value of this copy; grows with every publish (-1: nothing read yet) */
  seq: number;
  simTime: number;
  physicsMs: number;
  assistForce: number;
  assistTorque: number;
  resetCount: number;
  contactsReactorActor: number;
  contactsReactorFloor: number;
  controlStep: number;
  queuedFrames: number;
  paused: boolean;
  /** the last control step ran the tracking policy (else PD + root assist) */
  policyActive: boolean;
  policyMs: number;
  reactorBodies: Float64Array;
  actorBodies: Float64Array;
  reactorJoints: Float64Array;
  actorJoints: Float64Array;
  reactorState: Float64Array;
  /** the whole payload copy */
  raw: Float64Array;
}

export function createState(layout: StateLayout): PhysicsState {
  const raw = new Float64Array(layout.length);
  const v = (at: number, n: number) => raw.subarray(at, at + n);
  return {
    seq: -1, simTime: 0, physicsMs: 0, assistForce: 0, assistTorque: 0, resetCount: 0,
    contactsReactorActor: 0, contactsReactorFloor: 0, controlStep: 0, queuedFrames: 0, paused: false,
    policyActive: false, policyMs: 0,
    reactorBodies: v(layout.reactorBodies, layout.nBodies * POSE),
    actorBodies: v(layout.actorBodies, layout.nBodies * POSE),
    reactorJoints: v(layout.reactorJoints, layout.nJoints * 3),
    actorJoints: v(layout.actorJoints, layout.nJoints * 3),
    reactorState: v(layout.reactorState, reactorStateSize(layout.nHinges)),
    raw,
  };
}

/** Fills the scalar fields of `s` from its `raw` copy. */
export function decodeScalars(layout: StateLayout, s: PhysicsState): void {
  const r = s.raw, o = layout.scalars;
  s.simTime = r[o + SCALAR.SIM_TIME];
  s.physicsMs = r[o + SCALAR.PHYSICS_MS];
  s.assistForce = r[o + SCALAR.ASSIST_FORCE];
  s.assistTorque = r[o + SCALAR.ASSIST_TORQUE];
  s.resetCount = r[o + SCALAR.RESET_COUNT];
  s.contactsReactorActor = r[o + SCALAR.CONTACTS_REACTOR_ACTOR];
  s.contactsReactorFloor = r[o + SCALAR.CONTACTS_REACTOR_FLOOR];
  s.controlStep = r[o + SCALAR.CONTROL_STEP];
  s.queuedFrames = r[o + SCALAR.QUEUED_FRAMES];
  s.paused = r[o + SCALAR.PAUSED] !== 0;
  s.policyActive = r[o + SCALAR.TRACKER] !== 0;
  s.policyMs = r[o + SCALAR.POLICY_MS];
}

/** Reads a consistent state copy into `s`; returns false (s unchanged) if none was available. */
export function readState(v: SharedView, layout: StateLayout, s: PhysicsState, scratch?: Float64Array): boolean {
  const tmp = scratch ?? new Float64Array(layout.length);
  const seq = seqRead(v, tmp);
  if (seq < 0) return false;
  s.raw.set(tmp);
  s.seq = seq;
  decodeScalars(layout, s);
  return true;
}

/* ---------------------------------------------------------------- messages */

/** Settings the main thread may change at any time. */
export interface PhysicsSettings {
  /** root-assist strength 0..1 (0: none; 1: full spring–damper up to the caps) */
  assist: number;
  /** cap on the assist force, N */
  assistMaxForce: number;
  /** cap on the assist torque, N·m */
  assistMaxTorque: number;
  /** when true the worker keeps publishing heartbeats but does not step */
  paused: boolean;
  /** simulated seconds per wall second (1 = real time); the worker never runs more than maxCatchUp steps per tick */
  timeScale: number;
  /**
   * 'policy': the tracking policy drives the reactor with no root assist (when policy.onnx
   * loaded; until then, and without one, PD + assist); 'pd': PD tracking + the root assist.
   * `?tracker=policy|pd` and the HUD switch set it.
   */
  tracker: Tracker;
}

export type Tracker = 'policy' | 'pd';

/** policy.onnx + policy.json as the main thread fetched them (the worker checks them against the model). */
export interface PolicyFiles {
  model: Uint8Array;
  modelFile: string;
  sidecar: unknown;
  sidecarFile: string;
}

export const DEFAULT_SETTINGS: PhysicsSettings = {
  assist: 1,
  assistMaxForce: 500,
  assistMaxTorque: 250,
  paused: false,
  timeScale: 1,
  // PD + assist until the shipped policy passes the quality gate (tests/e2e/policy.test.mjs: 60 s of
  // puppeting without a fall; docs/policy/README.md): today it falls within seconds on the page's plans.
  tracker: 'pd',
};

/** main → worker */
export type ToWorker =
  | {
      type: 'init';
      /** MJCF text of humanoid.xml and the name it is reported under in errors */
      xml: string;
      xmlFile: string;
      /** skeleton.json, already validated by parseSkeleton on the main thread */
      skeleton: Skeleton;
      state: SharedArrayBuffer;
      input: SharedArrayBuffer;
      settings: PhysicsSettings;
      /** after a restart: the last published payload (a `PhysicsState.raw` copy) to resume from */
      resume?: Float64Array;
      /** the tracking policy, if the page has one */
      policy?: PolicyFiles;
    }
  | {
      type: 'reference';
      /** n × referenceFrameSize(nHinges) floats, 30 fps: root pos, root quat, hinges (Y-up) */
      frames: Float64Array;
      /** sim time of frames[0]; omitted: the next control step */
      t0?: number;
      /** true: drop what is queued first; false: append after the last queued frame */
      replace: boolean;
      /**
       * the reactor's reset count the frames were planned from; fewer than the worker's: planned before a reset
       * that has happened since, and dropped (followed, they dragged the body back to where it was)
       */
      resets?: number;
    }
  /**
   * the plan's actor part ŷ for the tracking policy: n × nJoints × 3 Y-up joint positions at
   * 30 fps, frame 0 at sim time t0; replaces the previous one
   */
  | { type: 'actor-plan'; joints: Float64Array; t0: number }
  | { type: 'settings'; settings: Partial<PhysicsSettings> }
  /** reset the reactor standing where it is (default pose, zero velocity) */
  | { type: 'reset'; home?: boolean }
  /** fault injection for tests: 'throw' raises an uncaught error, 'hang' stops the event loop */
  | { type: 'debug-crash'; mode?: 'throw' | 'hang' }
  /** fault injection for tests: writes NaN into the reactor's qvel */
  | { type: 'debug-nan' }
  /** to a standby worker: start loading the policy now, so that a restart does not wait for it */
  | { type: 'preload-policy'; policy: PolicyFiles };

/** worker → main */
export type FromWorker =
  | {
      type: 'ready';
      protocol: number;
      /** MuJoCo timestep, s; substeps per control step; control rate, Hz */
      timestep: number;
      substeps: number;
      fps: number;
    }
  /** a load failure; the worker stays alive but does not simulate */
  | { type: 'error'; file: string; reason: string }
  /** the tracking policy loaded (training: policy.json's record) or could not be used */
  | { type: 'policy'; ok: true; training: Record<string, unknown>; fallHeight: number }
  | { type: 'policy'; ok: false; file: string; reason: string }
  /** the reactor was reset; reason e.g. 'nan', 'qacc', 'qvel', 'below-floor', 'far-away', 'mujoco-warning', 'request' */
  | { type: 'reset'; reason: string; simTime: number; count: number };
