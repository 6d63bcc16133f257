/**
 * The physics Web Worker: a thin message shell around Simulation. It runs the
 * simulation against the wall clock (timeScale sim seconds per wall second),
 * reads the actor's pose from the input shared buffer before each control step
 * and publishes the state into the state shared buffer after each one.
 * Protocol and layout: src/core/protocol.ts and workers/physics/README.md.
 */

import {
  DEFAULT_SETTINGS, HEADER, POSE, PROTOCOL_VERSION, layoutForSkeleton, seqRead, seqWrite, sharedView,
  type FromWorker, type PhysicsSettings, type SharedView, type StateLayout, type ToWorker,
} from '../../src/core/protocol';
import { Policy, PolicyError, buildObservation, parsePolicySpec } from './policy';
import { ModelError, Simulation } from './simulation';

/** At most this many control steps per tick: a slow machine runs slower than real time instead of spiralling. */
const MAX_CATCH_UP = 4;
/** Tick period while paused (heartbeat only). */
const IDLE_TICK_MS = 50;

const scope = self as unknown as DedicatedWorkerGlobalScope;
// Start loading MuJoCo before init arrives: a standby worker is then ready to take over in milliseconds.
const mujocoReady = import('mujoco').then((m) => m.default());
mujocoReady.catch(() => {}); // reported by init
const post = (m: FromWorker): void => scope.postMessage(m);

let sim: Simulation | null = null;
let layout: StateLayout;
let stateView: SharedView;
let inputView: SharedView;
let actorCopy: Float64Array;
let actorSeq = -1;
let settings: PhysicsSettings = { ...DEFAULT_SETTINGS };
let budget = 0;
let lastTick = 0;
/** the tracking policy once loaded, and its observation buffer */
let policy: Policy | null = null;
/** a standby worker's policy session, made before it is needed (ort's WASM start takes a while) */
let preloaded: Promise<Policy | PolicyError> | null = null;
let obs: Float32Array = new Float32Array(0);

function publish(): void {
  const s = sim!;
  seqWrite(stateView, (d) => s.writeState(d, layout, settings.paused));
}

function readActor(): void {
  const seq = seqRead(inputView, actorCopy);
  if (seq >= 0 && seq !== actorSeq) {
    actorSeq = seq;
    sim!.setActor(actorCopy);
  }
}

function reportReset(reason: string): void {
  const s = sim!;
  post({ type: 'reset', reason, simTime: s.simTime, count: s.resetCount });
}

/** One control step: the policy's actions when it drives (settings.tracker), else PD + assist. */
async function controlStep(s: Simulation): Promise<void> {
  readActor();
  const reset = s.beginStep();
  let actions: Float32Array | null = null;
  if (policy && settings.tracker === 'policy') {
    const t0 = performance.now();
    try {
      buildObservation(policy.spec, s.policyInputs()!, obs);
      actions = await policy.act(obs);
    } catch (e) {
      dropPolicy(new PolicyError(policy.spec.file, `stopped working (${(e as Error).message ?? e})`));
    }
    s.policyMs = performance.now() - t0;
  }
  const r = s.finishStep(actions, reset);
  publish();
  if (r.reset) reportReset(r.reset);
}

/** tick() on the event loop; a throw inside becomes the worker's error event (the client restarts it). */
function loop(): void {
  tick().catch((e) => setTimeout(() => {
    throw e;
  }));
}

async function tick(): Promise<void> {
  const s = sim!;
  Atomics.add(stateView.header, HEADER.HEARTBEAT, 1);
  const now = performance.now();
  if (settings.paused) {
    lastTick = now;
    budget = 0;
    setTimeout(loop, IDLE_TICK_MS);
    return;
  }
  budget += ((now - lastTick) / 1000) * settings.timeScale;
  lastTick = now;
  let n = 0;
  while (budget >= s.controlDt && n < MAX_CATCH_UP) {
    await controlStep(s);
    budget -= s.controlDt;
    n++;
  }
  if (n === MAX_CATCH_UP) budget = Math.min(budget, s.controlDt);
  const wait = ((s.controlDt - budget) / Math.max(settings.timeScale, 1e-3)) * 1000;
  setTimeout(loop, Math.max(0, Math.min(IDLE_TICK_MS, wait)));
}

/** Loads and attaches the policy; a policy that cannot be used is reported and the reactor is PD-tracked. */
async function loadPolicy(files: NonNullable<Extract<ToWorker, { type: 'init' }>['policy']>, s: Simulation): Promise<void> {
  try {
    const spec = parsePolicySpec(files.sidecar, files.sidecarFile, s.skeleton, s.actuators(), s.skeleton.fps);
    const early = preloaded && (await preloaded);
    const p = early instanceof Policy ? early.withSpec(spec) : await Policy.load(files.model, files.modelFile, spec);
    s.attachPolicy(spec);
    obs = new Float32Array(spec.obsSize);
    policy = p;
    post({ type: 'policy', ok: true, training: spec.training, fallHeight: spec.fallHeight });
  } catch (e) {
    const err = e instanceof PolicyError ? e : new PolicyError(files.modelFile, (e as Error).message ?? String(e));
    post({ type: 'policy', ok: false, file: err.file, reason: err.problem });
  }
}

/**
 * The ONNX session alone (its spec is checked against the model at init): a standby that
 * already has it takes over from a crashed worker in milliseconds.
 */
function preloadPolicy(files: NonNullable<Extract<ToWorker, { type: 'init' }>['policy']>): void {
  const j = files.sidecar as { observation?: { size?: number }; action?: { actuators?: unknown[] } };
  const size = j.observation?.size, nu = j.action?.actuators?.length;
  if (typeof size !== 'number' || typeof nu !== 'number') return;
  const loose = { obsSize: size, ctrlLow: new Float64Array(nu) } as Parameters<typeof Policy.load>[2];
  preloaded = Policy.load(files.model, files.modelFile, loose).catch((e) => e as PolicyError);
}

/** A policy that failed mid-run: PD + assist from now on, and the page is told. */
function dropPolicy(e: PolicyError): void {
  const p = policy;
  policy = null;
  sim?.detachPolicy();
  void p?.release().catch(() => {});
  post({ type: 'policy', ok: false, file: e.file, reason: e.problem });
}

async function init(m: Extract<ToWorker, { type: 'init' }>): Promise<void> {
  let mj;
  try {
    mj = await mujocoReady;
  } catch (e) {
    return post({ type: 'error', file: 'mujoco.wasm', reason: `MuJoCo WASM did not load (${(e as Error).message ?? e})` });
  }
  try {
    sim = Simulation.load(mj, m.xml, m.xmlFile, m.skeleton);
  } catch (e) {
    if (e instanceof ModelError) return post({ type: 'error', file: e.file, reason: e.reason });
    return post({ type: 'error', file: m.xmlFile, reason: (e as Error).message ?? String(e) });
  }
  // The policy before 'ready': its WASM start-up may block this thread for a while, which the
  // client's heartbeat watchdog (armed at 'ready') would take for a hung worker.
  if (m.policy) await loadPolicy(m.policy, sim);
  try {
    start(m, sim);
  } catch (e) {
    sim = null;
    post({ type: 'error', file: 'workers/physics/worker.ts', reason: `could not start: ${(e as Error).message ?? e}` });
  }
}

function start(m: Extract<ToWorker, { type: 'init' }>, s: Simulation): void {
  layout = layoutForSkeleton(m.skeleton);
  stateView = sharedView(m.state, layout.length);
  inputView = sharedView(m.input, m.skeleton.nBodies * POSE);
  actorCopy = new Float64Array(m.skeleton.nBodies * POSE);
  // A predecessor killed mid-write leaves the seqlock odd; this worker is the writer now.
  const seq = Atomics.load(stateView.header, HEADER.SEQ);
  if (seq & 1) Atomics.store(stateView.header, HEADER.SEQ, seq + 1);
  settings = { ...m.settings };
  s.setSettings(settings);
  // The actor first: resume's mj_forward then places its bodies too.
  readActor();
  if (m.resume) s.resume(m.resume, layout);
  publish();
  post({ type: 'ready', protocol: PROTOCOL_VERSION, timestep: s.timestep, substeps: s.substeps, fps: m.skeleton.fps });
  lastTick = performance.now();
  loop();
}

scope.addEventListener('message', (ev: MessageEvent<ToWorker>) => {
  const m = ev.data;
  if (m.type === 'init') {
    void init(m);
    return;
  }
  if (m.type === 'preload-policy') {
    preloadPolicy(m.policy);
    return;
  }
  if (m.type === 'debug-crash') {
    if (m.mode === 'hang') for (;;);
    throw new Error('debug-crash: physics worker crashed on request');
  }
  if (!sim) return;
  switch (m.type) {
    case 'reference':
      if (m.resets === undefined || m.resets >= sim.resetCount) sim.setReference(m.frames, m.t0, m.replace);
      break;
    case 'actor-plan':
      sim.setActorPlan(m.joints, m.t0);
      break;
    case 'settings':
      settings = { ...settings, ...m.settings };
      sim.setSettings(settings);
      publish();
      break;
    case 'reset':
      reportReset(sim.reset('request', m.home === true));
      publish();
      break;
    case 'debug-nan':
      sim.injectNaN();
      break;
  }
});
