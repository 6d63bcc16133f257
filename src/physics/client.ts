/**
 * Main-thread side of the physics worker: spawns it, feeds it (actor poses
 * through shared memory, reference frames and settings as messages), reads its
 * published state without tearing, and restarts it when it dies (error event or
 * heartbeat timeout), resuming from the last state it published.
 *
 * Usage:
 *   const files = await fetchModelFiles();              // /models/humanoid.xml + skeleton.json
 *   const physics = await PhysicsClient.create(files);
 *   physics.setActorPoses(poses);                       // every frame, nBodies × 7, Y-up
 *   physics.pushReference(frames, { replace: true });   // when the planner has a plan
 *   const s = physics.read();                           // every frame; s.reactorBodies, …
 */

import {
  DEFAULT_SETTINGS, HEADER, POSE, PROTOCOL_VERSION, createShared, createState, inputBytes, layoutForSkeleton,
  readState, referenceFrameSize, seqWrite, sharedView,
  type FromWorker, type PhysicsSettings, type PhysicsState, type PolicyFiles, type SharedView, type StateLayout, type ToWorker,
} from '../core/protocol';
import { parseSkeletonText, type Skeleton } from '../core/skeleton';
import { FileError, fetchOrFail } from '../core/errors';

/** What a Worker must offer; a DOM Worker does. Tests pass a Node worker_threads adapter. */
export interface WorkerLike {
  postMessage(message: unknown, transfer?: Transferable[]): void;
  terminate(): void;
  addEventListener(type: 'message' | 'error' | 'messageerror', listener: (ev: any) => void): void;
}

/** The model files as the main thread fetched them. */
export interface ModelFiles {
  xml: string;
  /** name used in error messages, e.g. '/models/humanoid.xml' */
  xmlFile: string;
  skeleton: Skeleton;
  /** the tracking policy (optional: without it the reactor is PD-tracked with the root assist) */
  policy?: PolicyFiles;
}

/** A load failure (bad file, MuJoCo compile error): names the file and the reason. */
export class PhysicsLoadError extends FileError {
  override readonly name = 'PhysicsLoadError';
}

/** policy.onnx / policy.json missing or unusable: the page runs PD + root assist instead. */
export class PolicyLoadError extends FileError {
  override readonly name = 'PolicyLoadError';
}

/** Where the tracking policy stands: loading, driving (or ready to), or why not. */
export type PolicyStatus =
  | { state: 'none' }
  | { state: 'loading' }
  | { state: 'ready'; training: Record<string, unknown>; /** head below this (m, Y-up height) = fallen */ fallHeight: number }
  | { state: 'error'; file: string; reason: string };

export interface PhysicsClientOptions extends ModelFiles {
  settings?: Partial<PhysicsSettings>;
  /** defaults to the real module worker at workers/physics/worker.ts */
  createWorker?: () => WorkerLike;
  /** no heartbeat for this long after ready → the worker is considered dead and restarted (ms) */
  heartbeatTimeoutMs?: number;
  /** how long to wait for 'ready' before giving up (ms) */
  initTimeoutMs?: number;
  /**
   * Keep a second worker with MuJoCo already loaded, so a restart takes
   * milliseconds instead of a WASM load (default true; costs one more WASM heap).
   */
  standby?: boolean;
}

export interface PhysicsEvents {
  /** the worker is up (first start and after every restart) */
  ready: { restarts: number; timestep: number; substeps: number; fps: number };
  /** the reactor was reset (fault or request) */
  reset: { reason: string; simTime: number; count: number };
  /** the worker died and a new one is being started, resuming from `simTime` */
  restart: { reason: string; restarts: number; simTime: number };
  /** a worker failed to load (after a restart; the first load rejects create() instead) */
  error: PhysicsLoadError;
  /** the tracking policy loaded, or could not be used (then the reactor is PD-tracked with the assist) */
  policy: PolicyStatus;
}

type Listener<K extends keyof PhysicsEvents> = (e: PhysicsEvents[K]) => void;

const defaultWorker = (): WorkerLike =>
  new Worker(new URL('../../workers/physics/worker.ts', import.meta.url), { type: 'module', name: 'physics' });

/** Fetches humanoid.xml and skeleton.json (validated); errors name the URL and the problem. */
export async function fetchModelFiles(base = '/models/'): Promise<ModelFiles> {
  const get = async (name: string): Promise<[string, string]> => {
    const url = base + name;
    return [url, await (await fetchOrFail(url, PhysicsLoadError)).text()];
  };
  const [[xmlFile, xml], [skelFile, skelText]] = await Promise.all([get('humanoid.xml'), get('skeleton.json')]);
  return { xml, xmlFile, skeleton: parseSkeletonText(skelText, skelFile) };
}

/** Fetches policy.onnx + policy.json; throws PolicyLoadError naming the file (the worker checks the contents). */
export async function fetchPolicyFiles(base = '/models/'): Promise<PolicyFiles> {
  const sidecarFile = base + 'policy.json', modelFile = base + 'policy.onnx';
  const [sj, mb] = await Promise.all([fetchOrFail(sidecarFile, PolicyLoadError), fetchOrFail(modelFile, PolicyLoadError)]);
  let sidecar: unknown;
  try {
    sidecar = await sj.json();
  } catch {
    throw new PolicyLoadError(sidecarFile, 'not valid JSON');
  }
  return { model: new Uint8Array(await mb.arrayBuffer()), modelFile, sidecar, sidecarFile };
}

export class PhysicsClient {
  readonly skeleton: Skeleton;
  readonly layout: StateLayout;
  /** number of times the worker was restarted after dying */
  restarts = 0;
  /** MuJoCo timestep and substeps per control step, from the worker's 'ready' */
  timestep = 0;
  substeps = 0;
  /** the tracking policy's state (every restarted worker loads it again) */
  policy: PolicyStatus;

  private worker: WorkerLike | null = null;
  private spare: WorkerLike | null = null;
  private readonly stateBuf: SharedArrayBuffer;
  private readonly inputBuf: SharedArrayBuffer;
  private readonly stateView: SharedView;
  private readonly inputView: SharedView;
  private readonly state: PhysicsState;
  /** last state seen by the watchdog: what a restarted worker resumes from */
  private readonly lastGood: PhysicsState;
  private readonly scratch: Float64Array;
  private settings: PhysicsSettings;
  /** reference messages since the last `replace`, re-sent after a restart; likewise the last actor plan */
  private references: Extract<ToWorker, { type: 'reference' }>[] = [];
  private actorPlan: Extract<ToWorker, { type: 'actor-plan' }> | null = null;
  private listeners = new Map<keyof PhysicsEvents, Set<(e: never) => void>>();
  private watchdog: ReturnType<typeof setInterval> | null = null;
  private lastBeat = 0;
  private beatAt = 0;
  private alive = false;
  private disposed = false;

  private constructor(private readonly opts: PhysicsClientOptions) {
    this.skeleton = opts.skeleton;
    this.layout = layoutForSkeleton(opts.skeleton);
    this.stateBuf = createShared(this.layout.bytes);
    this.inputBuf = createShared(inputBytes(this.skeleton.nBodies));
    this.stateView = sharedView(this.stateBuf, this.layout.length);
    this.inputView = sharedView(this.inputBuf, this.skeleton.nBodies * POSE);
    this.state = createState(this.layout);
    this.lastGood = createState(this.layout);
    this.scratch = new Float64Array(this.layout.length);
    this.settings = { ...DEFAULT_SETTINGS, ...opts.settings };
    this.policy = opts.policy ? { state: 'loading' } : { state: 'none' };
  }

  /** Starts the worker; rejects with PhysicsLoadError if the model does not load. */
  static async create(opts: PhysicsClientOptions): Promise<PhysicsClient> {
    if (typeof SharedArrayBuffer === 'undefined')
      throw new Error('SharedArrayBuffer is unavailable: the page must be cross-origin isolated (COOP/COEP headers)');
    const c = new PhysicsClient(opts);
    await c.start(undefined);
    c.watchdog = setInterval(() => c.check(), 100);
    return c;
  }

  /**
   * The latest consistent state (the same object every call, updated in place
   * when the worker published something new). Y-up; see src/core/protocol.ts.
   */
  read(): PhysicsState {
    readState(this.stateView, this.layout, this.state, this.scratch);
    return this.state;
  }

  /** The actor's body poses, nBodies × 7 (pos xyz, quat wxyz), Y-up world, skeleton body order. */
  setActorPoses(poses: ArrayLike<number>): void {
    const n = this.skeleton.nBodies * POSE;
    if (poses.length !== n) throw new Error(`setActorPoses: expected ${n} floats (${this.skeleton.nBodies} bodies × 7), got ${poses.length}`);
    seqWrite(this.inputView, (d) => d.set(poses));
  }

  /**
   * Queues reference frames (30 fps; each root pos 3, root quat 4, hinges nHinges; Y-up).
   * t0: sim time of frames[0] (default: the next control step). replace: drop what is queued.
   */
  pushReference(frames: Float64Array, opts: { t0?: number; replace?: boolean; resets?: number } = {}): void {
    const size = referenceFrameSize(this.skeleton.nHinges);
    if (frames.length === 0 || frames.length % size !== 0)
      throw new Error(`pushReference: frames must be a non-empty multiple of ${size} floats, got ${frames.length}`);
    if (!frames.every(Number.isFinite)) throw new Error('pushReference: frames contain NaN or infinity');
    const msg: ToWorker = { type: 'reference', frames: frames.slice(), t0: opts.t0, replace: opts.replace ?? true, resets: opts.resets };
    if (msg.replace) this.references = [];
    this.references.push({ ...msg, frames: msg.frames.slice() });
    this.post(msg, [msg.frames.buffer]);
  }

  /**
   * The planned actor ŷ (n × nJoints × 3 Y-up joints at 30 fps from sim time t0), for the
   * tracking policy's actor-aware input; where it does not cover the present, ŷ = the captured actor.
   */
  pushActorPlan(joints: Float64Array, t0: number): void {
    const n = this.skeleton.nJoints * 3;
    if (joints.length === 0 || joints.length % n !== 0) throw new Error(`pushActorPlan: joints must be a non-empty multiple of ${n} floats`);
    this.actorPlan = { type: 'actor-plan', joints: joints.slice(), t0 };
    this.post({ ...this.actorPlan, joints: joints.slice() });
  }

  /** Drops all queued reference frames: the reactor holds the standing idle reference. */
  clearReference(): void {
    this.references = [];
    this.post({ type: 'reference', frames: new Float64Array(0), replace: true });
  }

  setSettings(settings: Partial<PhysicsSettings>): void {
    this.settings = { ...this.settings, ...settings };
    this.post({ type: 'settings', settings });
  }

  getSettings(): PhysicsSettings {
    return { ...this.settings };
  }

  /** Resets the reactor standing (default pose, zero velocity) where it is, or at home: where it stood at the start; a 'reset' event follows. */
  resetReactor(where: 'here' | 'home' = 'here'): void {
    this.post({ type: 'reset', home: where === 'home' });
  }

  /** Test hook: makes the worker die ('throw': uncaught error; 'hang': stuck event loop). */
  debugCrash(mode: 'throw' | 'hang' = 'throw'): void {
    this.post({ type: 'debug-crash', mode });
  }

  /** Test hook: writes NaN into the reactor's velocities; the worker must reset it. */
  debugNaN(): void {
    this.post({ type: 'debug-nan' });
  }

  on<K extends keyof PhysicsEvents>(type: K, fn: Listener<K>): () => void {
    let set = this.listeners.get(type);
    if (!set) this.listeners.set(type, (set = new Set()));
    set.add(fn);
    return () => void set.delete(fn);
  }

  /** Stops the worker and the watchdog. */
  dispose(): void {
    this.disposed = true;
    if (this.watchdog) clearInterval(this.watchdog);
    this.worker?.terminate();
    this.spare?.terminate();
    this.worker = this.spare = null;
    this.alive = false;
  }

  /* ---------------------------------------------------------- internals */

  private emit<K extends keyof PhysicsEvents>(type: K, e: PhysicsEvents[K]): void {
    for (const fn of this.listeners.get(type) ?? []) (fn as Listener<K>)(e);
  }

  private post(msg: ToWorker, transfer: Transferable[] = []): void {
    // While a restart is loading, the new worker gets the same messages after 'ready'
    // (settings and references are replayed from this.settings / this.references).
    if (this.alive) this.worker?.postMessage(msg, transfer);
  }

  private spawn(): WorkerLike {
    return (this.opts.createWorker ?? defaultWorker)();
  }

  private start(resume: Float64Array | undefined): Promise<void> {
    const worker = this.spare ?? this.spawn();
    this.spare = null;
    this.worker = worker;
    this.alive = false;
    return new Promise<void>((resolve, reject) => {
      let settled = false;
      const timer = setTimeout(() => fail(new PhysicsLoadError(this.opts.xmlFile, 'physics worker did not start in time')), this.opts.initTimeoutMs ?? 30_000);
      const fail = (e: PhysicsLoadError) => {
        clearTimeout(timer);
        if (settled) return;
        settled = true;
        if (this.worker === worker) this.worker = null;
        worker.terminate();
        reject(e);
      };
      worker.addEventListener('message', (ev: MessageEvent<FromWorker>) => {
        if (this.worker !== worker) return;
        const m = ev.data;
        if (m.type === 'ready') {
          if (m.protocol !== PROTOCOL_VERSION) return fail(new PhysicsLoadError('workers/physics/worker.ts', `protocol ${m.protocol}, client ${PROTOCOL_VERSION}`));
          clearTimeout(timer);
          settled = true;
          if (this.disposed) return void worker.terminate();
          this.timestep = m.timestep;
          this.substeps = m.substeps;
          this.alive = true;
          this.beatAt = performance.now();
          this.lastBeat = Atomics.load(this.stateView.header, HEADER.HEARTBEAT);
          for (const r of this.references) worker.postMessage({ ...r, frames: r.frames.slice() });
          if (this.actorPlan) worker.postMessage({ ...this.actorPlan, joints: this.actorPlan.joints.slice() });
          if (this.opts.standby ?? true) {
            this.spare = this.spawn();
            if (this.opts.policy) this.spare.postMessage({ type: 'preload-policy', policy: this.opts.policy } satisfies ToWorker);
          }
          this.emit('ready', { restarts: this.restarts, timestep: m.timestep, substeps: m.substeps, fps: m.fps });
          resolve();
        } else if (m.type === 'error') {
          fail(new PhysicsLoadError(m.file, m.reason));
        } else if (m.type === 'reset') {
          this.emit('reset', { reason: m.reason, simTime: m.simTime, count: m.count });
        } else if (m.type === 'policy') {
          const was = this.policy.state;
          this.policy = m.ok ? { state: 'ready', training: m.training, fallHeight: m.fallHeight } : { state: 'error', file: m.file, reason: m.reason };
          if (this.policy.state !== was || !m.ok) this.emit('policy', this.policy);
        }
      });
      worker.addEventListener('error', (ev: ErrorEvent) => {
        ev.preventDefault?.();
        if (this.worker !== worker) return;
        if (!settled) fail(new PhysicsLoadError('workers/physics/worker.ts', `worker failed to start: ${ev.message ?? ev}`));
        else this.restart(`worker error: ${ev.message ?? 'unknown'}`);
      });
      worker.addEventListener('messageerror', () => {
        if (this.worker === worker && settled) this.restart('worker messageerror');
      });
      const init: ToWorker = {
        type: 'init', xml: this.opts.xml, xmlFile: this.opts.xmlFile, skeleton: this.skeleton,
        state: this.stateBuf, input: this.inputBuf, settings: this.settings, resume, policy: this.opts.policy,
      };
      worker.postMessage(init);
    });
  }

  /** Watchdog tick: remember the last good state; restart a worker whose heartbeat stopped. */
  private check(): void {
    if (!this.alive || this.disposed) return;
    readState(this.stateView, this.layout, this.lastGood, this.scratch);
    const beat = Atomics.load(this.stateView.header, HEADER.HEARTBEAT);
    const now = performance.now();
    if (beat !== this.lastBeat) {
      this.lastBeat = beat;
      this.beatAt = now;
    } else if (now - this.beatAt > (this.opts.heartbeatTimeoutMs ?? 600)) {
      this.restart(`no heartbeat for ${Math.round(now - this.beatAt)} ms`);
    }
  }

  private restart(reason: string): void {
    if (this.disposed || !this.alive) return;
    this.alive = false;
    this.worker?.terminate();
    this.worker = null;
    this.restarts++;
    // The dead worker's last publish is still in shared memory (unless it died mid-write).
    readState(this.stateView, this.layout, this.lastGood, this.scratch);
    const resume = this.lastGood.seq >= 0 ? this.lastGood.raw.slice() : undefined;
    this.emit('restart', { reason, restarts: this.restarts, simTime: this.lastGood.simTime });
    // A standby that failed to load is replaced by a fresh worker; a model that cannot load fails every time.
    const attempt = (n: number): void =>
      void this.start(resume).catch((e: PhysicsLoadError) => (n < 3 && !this.disposed ? attempt(n + 1) : this.emit('error', e)));
    attempt(1);
  }
}
