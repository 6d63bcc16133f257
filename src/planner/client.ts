/**
 * Main-thread side of the planner: keeps the last H frames of both people (the
 * SIMULATED reactor — its own plan's posture at the simulated body's place, see history.ts —
 * and the actor as the physics saw them), asks the planner
 * worker for a plan every `stride` frames, and hands the reactor's part to the
 * physics as its reference, cross-faded from what it was following.
 *
 * Real-time discipline: update() never waits. While a plan is out, the reactor
 * keeps following the previous one. Plans that take too long make the planner
 * degrade (a longer stride, then fewer DDIM steps); fast plans make it recover.
 * A failure (worker crash, a hang found by the plan timeout, a death found by the
 * worker's heartbeat falling silent) drops the reference, so the reactor stands
 * idle, and the worker is restarted (from a standby that already loaded the
 * model). A model that never loaded is not retried: the file is at fault.
 */

import type { PhysicsState } from '../core/protocol';
import type { Skeleton } from '../core/skeleton';
import { blendPlans, type TimedReference } from './blend';
import { alignHistory, keepBoneLengths, trustPlan } from './history';
import type { Backend, FromPlanner, ToPlanner } from './protocol';
import { parseSidecarText, type PlannerSidecar, SidecarError } from './sidecar';
import { FileError, fetchOrFail } from '../core/errors';

export interface WorkerLike {
  postMessage(message: unknown, transfer?: Transferable[]): void;
  terminate(): void;
  addEventListener(type: 'message' | 'error' | 'messageerror', listener: (ev: any) => void): void;
}

/** What the planner needs of the physics client. */
export interface ReferenceSink {
  pushReference(frames: Float64Array, opts: { t0?: number; replace?: boolean; resets?: number }): void;
  /** the plan's actor part ŷ (F × J × 3), for the tracking policy */
  pushActorPlan?(joints: Float64Array, t0: number): void;
  clearReference(): void;
  /** the latest published state: a plan arriving between frames is timed by the physics' clock, not the last frame's */
  read(): PhysicsState;
}

export interface PlannerFiles {
  model: ArrayBuffer;
  modelFile: string;
  sidecar: PlannerSidecar;
}

export class PlannerLoadError extends FileError {
  override readonly name = 'PlannerLoadError';
}

/** Fetches planner.onnx + planner.json (validated); errors name the URL and the problem. */
export async function fetchPlannerFiles(base = '/models/'): Promise<PlannerFiles> {
  const get = async (name: string) => {
    const url = base + name;
    return { url, res: await fetchOrFail(url, PlannerLoadError) };
  };
  const [j, m] = await Promise.all([get('planner.json'), get('planner.onnx')]);
  const text = await j.res.text();
  const model = await m.res.arrayBuffer();
  let sidecar: PlannerSidecar;
  try {
    sidecar = parseSidecarText(text, j.url);
  } catch (e) {
    throw e instanceof SidecarError ? new PlannerLoadError(e.file, e.problem) : e;
  }
  return { model, modelFile: m.url, sidecar };
}

export type PlannerMode = 'loading' | 'full' | 'degraded' | 'fallback';

export interface PlannerSettings {
  /** re-plan every this many frames (the user's setting; degradation may lengthen it) */
  stride: number;
  /** frames over which a new plan is cross-faded in */
  fade: number;
  /** a plan out longer than this means the worker hung while beating (an await that never returns) (ms) */
  planTimeoutMs: number;
  /** no message (plan or heartbeat) from a ready worker for this long means it died (ms) */
  silenceTimeoutMs: number;
  /** off: the reactor stands idle, no plans are made */
  enabled: boolean;
  /** m: the reactor's history is its own plan, moved to where the simulated body is once that is further than this from the plan's (history.ts); 0: the simulated body as it is */
  historyDeadband: number;
  /** the plan-built history frames all moved by the latest frame's shift, so that the body's drift off a plan is not read as motion (history.ts alignHistory) */
  historyOneShift: boolean;
  /** the plan-built history frames with the skeleton's bone lengths (history.ts keepBoneLengths), so that the plans' bones do not grow from plan to plan */
  historyBoneLengths: boolean;
}

/** One plan as the reactor follows it. */
export interface Plan {
  id: number;
  /** sim time of the last history frame; future frame i is at histEnd + (i + 1) / fps */
  histEnd: number;
  /** F × 2 × J × 3 world positions of both people (actor ŷ and reactor x̂) */
  future: Float64Array;
  /** the reactor's reference as pushed (blended, from `reference.t0` on) */
  reference: TimedReference;
  steps: number;
  /** worker ms (features, DDIM, IK, total) and wall ms from request to arrival */
  ms: { encode: number; sample: number; ik: number; total: number; wall: number };
  /** sim seconds between the history's end and the plan's arrival */
  ageAtUse: number;
  prompted: boolean;
}

export interface PlannerEvents {
  ready: { backend: Backend; threads: number; restarts: number };
  plan: Plan;
  /** the planner failed: the reactor falls back to standing; a restart follows if `restarting`; file: the model file when it would not load */
  failure: { reason: string; file: string | null; restarting: boolean };
}

export interface PlannerClientOptions extends PlannerFiles {
  skeleton: Skeleton;
  physics: ReferenceSink;
  settings?: Partial<PlannerSettings>;
  createWorker?: () => WorkerLike;
  threads?: number;
  backends?: Backend[];
  /** consecutive failures (without a plan in between) allowed before giving up (default 5) */
  maxRestarts?: number;
  /** keep a second worker with the model loaded, so a restart takes milliseconds (default true) */
  standby?: boolean;
}

const defaultWorker = (): WorkerLike =>
  new Worker(new URL('../../workers/planner/worker.ts', import.meta.url), { type: 'module', name: 'planner' });

/**
 * A plan that takes more than this share of the stride's period makes the planner degrade; under LOW
 * (RECOVER_AFTER times running) lets it recover. Measured in simulated time, the physics' clock: where
 * the page runs slower than real time (settings.timeScale) a plan has as much more wall time.
 */
const HIGH = 0.6, LOW = 0.25;
const RECOVER_AFTER = 3;
const KEEP = 300;

export class PlannerClient {
  readonly sidecar: PlannerSidecar;
  mode: PlannerMode = 'loading';
  /** DDIM steps and stride in use now */
  steps: number;
  stride: number;
  backend: Backend | null = null;
  restarts = 0;
  /** the failure shown to the user, null while healthy */
  message: string | null = null;
  plan: Plan | null = null;
  /** the plan followed before `plan`: the history's cross-fade comes from it */
  private previous: Plan | null = null;
  /** recent plans: wall ms and age at use (s), for the HUD and the benchmark */
  readonly planMs: number[] = [];
  readonly ageAtUse: number[] = [];
  plansMade = 0;
  /** share of the simulated body's displacement from its plan in the last history frame (history.ts; 1 without a plan) */
  simWeight = 1;

  private settings: PlannerSettings;
  private worker: WorkerLike | null = null;
  private spare: { worker: WorkerLike; ready: Extract<FromPlanner, { type: 'ready' }> | null } | null = null;
  private readonly frame: number;
  private readonly history: Float32Array;
  /** each history frame's ground shift off its plan (x, z; NaN: the body itself), history.ts */
  private readonly shifts: Float32Array;
  private filled = 0;
  private lastStep = -1;
  private lastReset = -1;
  private simTime = 0;
  private lastFrameTime = 0;
  private framesSince = 0;
  private current: Float64Array;
  private text: Float32Array | null = null;
  /** the plan asked for and not answered yet; resets: the reset count its history saw (a reset seen since: its answer is dropped) */
  private inFlight: { id: number; sentAt: number; simSent: number; histEnd: number; prompted: boolean; resets: number } | null = null;
  private nextId = 1;
  private fastRun = 0;
  /** failures since the last plan: what the back-off and giving up count */
  private failStreak = 0;
  private everReady = false;
  /** when the current worker was last heard from (any message) */
  private heardAt = 0;
  private updatedAt = 0;
  private listeners = new Map<keyof PlannerEvents, Set<(e: never) => void>>();
  private disposed = false;
  private readonly size: number;

  constructor(private readonly opts: PlannerClientOptions) {
    const sc = (this.sidecar = opts.sidecar), skel = opts.skeleton;
    this.settings = { stride: sc.strideDefault, fade: 5, planTimeoutMs: 3000, silenceTimeoutMs: 600, enabled: true, historyDeadband: 0.1, historyOneShift: true, historyBoneLengths: true, ...opts.settings };
    this.steps = sc.steps;
    this.stride = this.settings.stride;
    this.frame = 2 * skel.nJoints * 3;
    this.history = new Float32Array(sc.history * this.frame);
    this.shifts = new Float32Array(2 * sc.history).fill(NaN);
    this.size = 7 + skel.nHinges;
    this.current = new Float64Array(this.size);
    this.start();
  }

  /** Call often (every frame, or on a timer as the page does) with the latest physics state; never blocks. */
  update(s: PhysicsState): void {
    if (s.seq < 0 || this.disposed) return;
    this.simTime = s.simTime;
    if (s.resetCount !== this.lastReset) {
      // after a reset the body jumped: a history spanning the jump would be a teleport. So would the plan in
      // flight, planned from before it: followed, it dragged the body back towards its old place with the
      // assist at its cap (in the page's calm test the reactor fell to a 0.72 m head within 0.5 s), and as
      // the next history its old posture carried a crouch through the reset
      this.lastReset = s.resetCount;
      this.filled = 0;
      this.plan = this.previous = null;
      // and the history is refilled from this state now: the physics publishes a reset without a control step,
      // so one already taken in was not taken in again, and the next request (due at once, there being no plan)
      // carried the whole pre-reset history. From a fallen body's, the plans' own posture (the next histories)
      // stayed broken for seconds while the body stood again, and it fell after them (the page's calm test)
      this.lastStep = -1;
    }
    if (s.controlStep !== this.lastStep) {
      const n = this.filled === 0 ? this.opts.sidecar.history : Math.min(this.opts.sidecar.history, Math.max(1, s.controlStep - this.lastStep));
      this.lastStep = s.controlStep;
      this.push(s, n);
      this.lastFrameTime = s.simTime;
      this.framesSince += n;
      this.current.set(s.reactorState.subarray(0, this.size));
    }
    const now = performance.now();
    if (this.inFlight && now - this.inFlight.sentAt > this.settings.planTimeoutMs) {
      this.fail(`no plan for ${Math.round(now - this.inFlight.sentAt)} ms (worker hung or died)`);
      return;
    }
    // a stall of this thread delays the worker's messages too: time the silence from after it
    if (now - this.updatedAt > this.settings.silenceTimeoutMs / 2) this.heardAt = Math.max(this.heardAt, now);
    this.updatedAt = now;
    if (this.mode !== 'loading' && this.mode !== 'fallback' && now - this.heardAt > this.settings.silenceTimeoutMs) {
      this.fail(`no word from the worker for ${Math.round(now - this.heardAt)} ms (it died)`);
      return;
    }
    if (this.mode === 'loading' || this.mode === 'fallback' || this.inFlight || !this.settings.enabled) return;
    if (this.filled < this.opts.sidecar.history) return; // (a non-finite state is not taken in)
    if (this.plan && this.framesSince < this.stride) return;
    this.request();
  }

  /** Prompt embedding for the next plans (null: unprompted). */
  setText(embedding: Float32Array | null): void {
    if (embedding && embedding.length !== this.sidecar.textDim)
      throw new Error(`setText: embedding must have ${this.sidecar.textDim} values, got ${embedding.length}`);
    this.text = embedding ? embedding.slice() : null;
  }

  setSettings(s: Partial<PlannerSettings>): void {
    this.settings = { ...this.settings, ...s };
    if (s.stride !== undefined) {
      if (!(Number.isInteger(s.stride) && s.stride >= 1 && s.stride <= this.sidecar.future))
        throw new Error(`stride must be an integer in 1..${this.sidecar.future}, got ${s.stride}`);
      this.stride = s.stride;
    }
    if (s.enabled === false) {
      this.plan = this.previous = null;
      this.opts.physics.clearReference();
    }
  }

  getSettings(): PlannerSettings {
    return { ...this.settings };
  }

  /** Whether the standby worker has loaded the model (a failure then costs a message, not a WASM load). */
  get standbyReady(): boolean {
    return !!this.spare?.ready;
  }

  /** Seconds since the followed plan's history ended (how old the reactor's plan is now); null without a plan. */
  planAge(): number | null {
    return this.plan ? this.simTime - this.plan.histEnd : null;
  }

  on<K extends keyof PlannerEvents>(type: K, fn: (e: PlannerEvents[K]) => void): () => void {
    let set = this.listeners.get(type);
    if (!set) this.listeners.set(type, (set = new Set()));
    set.add(fn as (e: never) => void);
    return () => void set.delete(fn as (e: never) => void);
  }

  /** Test hooks: 'throw' makes the worker throw; 'kill' terminates it without a word (found by the plan timeout). */
  debugCrash(mode: 'throw' | 'kill' = 'throw'): void {
    if (mode === 'kill') this.worker?.terminate();
    else this.worker?.postMessage({ type: 'debug-crash' } satisfies ToPlanner);
  }

  dispose(): void {
    this.disposed = true;
    this.worker?.terminate();
    this.dropSpare();
    this.worker = null;
  }

  /* ---------------------------------------------------------- internals */

  private emit<K extends keyof PlannerEvents>(type: K, e: PlannerEvents[K]): void {
    for (const fn of this.listeners.get(type) ?? []) (fn as (e: PlannerEvents[K]) => void)(e);
  }

  private push(s: PhysicsState, n: number): void {
    const { sidecar } = this.opts, J3 = this.opts.skeleton.nJoints * 3, f = this.frame, H = sidecar.history;
    const frame = new Float32Array(f);
    frame.set(s.actorJoints, sidecar.people.actor * J3);
    frame.set(s.reactorJoints, sidecar.people.reactor * J3);
    if (!frame.every(Number.isFinite)) return;
    const planned = this.plannedReactor(s.simTime);
    const r = sidecar.people.reactor * J3;
    let sx = NaN, sz = NaN;
    if (planned) {
      this.simWeight = trustPlan(frame.subarray(r, r + J3), planned, this.settings.historyDeadband);
      // (deadband 0: the frame is the body itself, and stays so)
      if (this.settings.historyDeadband > 0) {
        [sx, sz] = [frame[r] - planned[0], frame[r + 2] - planned[2]];
        if (this.settings.historyBoneLengths) keepBoneLengths(frame.subarray(r, r + J3), this.opts.skeleton.parents, this.opts.skeleton.offsets);
      }
    } else this.simWeight = 1;
    n = Math.min(n, H);
    this.history.copyWithin(0, n * f);
    this.shifts.copyWithin(0, 2 * n);
    for (let i = H - n; i < H; i++) {
      this.history.set(frame, i * f);
      this.shifts[2 * i] = sx;
      this.shifts[2 * i + 1] = sz;
    }
    this.filled = Math.min(H, this.filled + n);
  }

  /**
   * The reactor joints (J × 3) the physics was told to follow at sim time t, or null outside the plan:
   * the followed plan's, cross-faded from the previous plan's over the first `fade` frames as blendPlans
   * cross-fades the reference. Without the fade the history jumps from one plan to the next where the
   * new plan took over; when plans come as slowly as the stride, that jump is the history's last frame,
   * the planner reads it as a velocity and the reactor walks off (offline, the page's loop with plans
   * arriving a frame before the next request: a still reactor drifted 0.70 m in 10 s, median of 20
   * seeds, against 0.05 m with the fade).
   */
  private plannedReactor(t: number): Float64Array | null {
    const p = this.plan, fps = this.sidecar.fps, fade = this.settings.fade;
    const now = p && this.planFrame(p, t);
    if (!now) return null;
    const k = Math.round((t - p.reference.t0) * fps);
    const before = k >= 0 && k < fade && this.previous ? this.planFrame(this.previous, t) : null;
    if (!before) return now;
    const w = (k + 1) / (fade + 1), out = new Float64Array(now.length);
    for (let i = 0; i < out.length; i++) out[i] = (1 - w) * before[i] + w * now[i];
    return out;
  }

  /** A plan's reactor joints (J × 3) at sim time t, or null outside it. */
  private planFrame(p: Plan, t: number): Float64Array | null {
    const sc = this.sidecar;
    const i = Math.round((t - p.histEnd) * sc.fps) - 1, J3 = this.opts.skeleton.nJoints * 3, P = Object.keys(sc.people).length;
    if (i < 0 || i >= sc.future) return null;
    const at = (i * P + sc.people.reactor) * J3;
    return p.future.subarray(at, at + J3);
  }

  private start(): void {
    const spare = this.spare;
    this.spare = null;
    this.mode = 'loading';
    if (spare?.ready) {
      // the standby already loaded the model: taking over costs a message, not a WASM load
      this.worker = spare.worker;
      this.heardAt = performance.now();
      this.onMessage(spare.ready);
    } else {
      spare?.worker.terminate();
      this.worker = this.spawn();
    }
  }

  /** A worker with the model loading; its messages count only once it is this.worker. */
  private spawn(): WorkerLike {
    const w = (this.opts.createWorker ?? defaultWorker)();
    w.addEventListener('message', (ev: MessageEvent<FromPlanner>) => {
      if (w === this.worker) {
        this.heardAt = performance.now();
        this.onMessage(ev.data);
      }
      else if (w === this.spare?.worker) {
        if (ev.data.type === 'ready') this.spare.ready = ev.data;
        else if (ev.data.type === 'error') this.dropSpare();
      }
    });
    w.addEventListener('error', (ev: ErrorEvent) => {
      ev.preventDefault?.();
      if (w === this.worker) this.fail(`worker crashed (${ev.message ?? 'error'})`);
      else if (w === this.spare?.worker) this.dropSpare();
    });
    const msg: ToPlanner = {
      type: 'init', model: this.opts.model.slice(0), modelFile: this.opts.modelFile, sidecar: this.opts.sidecar,
      skeleton: this.opts.skeleton, threads: this.opts.threads ?? 1, backends: this.opts.backends ?? ['wasm'],
    };
    w.postMessage(msg, [msg.model]);
    return w;
  }

  private dropSpare(): void {
    this.spare?.worker.terminate();
    this.spare = null;
  }

  private onMessage(m: FromPlanner): void {
    if (m.type === 'ready') {
      this.backend = m.backend;
      this.everReady = true;
      this.mode = this.steps === this.sidecar.steps && this.stride === this.settings.stride ? 'full' : 'degraded';
      this.message = null;
      if (this.opts.standby !== false && !this.spare) this.spare = { worker: this.spawn(), ready: null };
      this.emit('ready', { backend: m.backend, threads: m.threads, restarts: this.restarts });
    } else if (m.type === 'error') {
      if (m.fatal) this.fail(m.reason, m.file);
    } else if (m.type === 'plan' && this.inFlight?.id === m.id) {
      if (this.inFlight.resets !== this.lastReset) this.inFlight = null;
      else this.accept(m);
    }
  }

  private request(): void {
    const id = this.nextId++;
    this.inFlight = { id, sentAt: performance.now(), simSent: this.simTime, histEnd: this.lastFrameTime, prompted: this.text !== null, resets: this.lastReset };
    this.framesSince = 0;
    const history = this.history.slice();
    if (this.settings.historyOneShift)
      alignHistory(history, this.shifts, this.frame, this.sidecar.people.reactor * this.opts.skeleton.nJoints * 3, this.opts.skeleton.nJoints);
    const msg: ToPlanner = { type: 'plan', id, history, text: this.text, steps: this.steps, seed: id };
    this.worker!.postMessage(msg, [history.buffer]);
  }

  /** The actor's joints (F × J × 3) out of a plan's future (F × people × J × 3). */
  private actorPart(future: Float64Array): Float64Array {
    const J3 = this.opts.skeleton.nJoints * 3, P = Object.keys(this.sidecar.people).length, a = this.sidecar.people.actor;
    const F = future.length / (P * J3), out = new Float64Array(F * J3);
    for (let f = 0; f < F; f++) out.set(future.subarray((f * P + a) * J3, (f * P + a + 1) * J3), f * J3);
    return out;
  }

  private accept(m: Extract<FromPlanner, { type: 'plan' }>): void {
    const req = this.inFlight!;
    this.inFlight = null;
    const wall = performance.now() - req.sentAt;
    const fps = this.sidecar.fps;
    const now = Math.max(this.simTime, this.opts.physics.read().simTime);
    const next: TimedReference = { frames: m.reference, t0: req.histEnd + 1 / fps };
    const reference = blendPlans(next, this.plan?.reference ?? null, this.current, now, this.size, fps, this.settings.fade);
    if (this.settings.enabled) {
      // a reset the physics has made but this thread not yet seen: the worker drops the frames (protocol.ts)
      this.opts.physics.pushReference(reference.frames, { t0: reference.t0, replace: true, resets: req.resets });
      this.opts.physics.pushActorPlan?.(this.actorPart(m.future), next.t0);
    }
    const plan: Plan = {
      id: m.id, histEnd: req.histEnd, future: m.future, reference, steps: m.steps, ms: { ...m.ms, wall },
      ageAtUse: now - req.histEnd, prompted: req.prompted,
    };
    this.previous = this.plan;
    this.plan = plan;
    this.plansMade++;
    this.failStreak = 0;
    keep(this.planMs, wall);
    keep(this.ageAtUse, plan.ageAtUse);
    this.adapt(now - req.simSent);
    this.emit('plan', plan);
  }

  /**
   * A longer stride, then fewer DDIM steps, when plans eat the stride's period (sim s); back again
   * (steps first) when they are fast. Stride first: one DDIM step plans clearly worse (Tab. 7 here:
   * FID 0.63 against 0.46 at 2 steps; offline, the page's wave clip was answered from a standing start
   * in 6 of 8 seeds at 1 step, 8 of 8 at 2) and buys little, the IK after the DDIM loop being half of
   * a plan's time or more.
   */
  private adapt(took: number): void {
    const period = this.stride / this.sidecar.fps;
    const maxStride = Math.max(this.settings.stride, this.sidecar.future - 2 * this.settings.fade);
    if (took > HIGH * period) {
      this.fastRun = 0;
      if (this.stride < maxStride) this.stride = Math.min(maxStride, this.stride + 5);
      else if (this.steps > 1) this.steps = Math.max(1, Math.floor(this.steps / 2));
    } else if (took < LOW * period && ++this.fastRun >= RECOVER_AFTER) {
      this.fastRun = 0;
      if (this.steps < this.sidecar.steps) this.steps = Math.min(this.sidecar.steps, this.steps + 1);
      else if (this.stride > this.settings.stride) this.stride = Math.max(this.settings.stride, this.stride - 5);
    }
    this.mode = this.steps === this.sidecar.steps && this.stride === this.settings.stride ? 'full' : 'degraded';
  }

  private fail(reason: string, file: string | null = null): void {
    if (this.disposed) return;
    this.worker?.terminate();
    this.worker = null;
    this.inFlight = null;
    this.plan = this.previous = null;
    this.mode = 'fallback';
    this.opts.physics.clearReference();
    this.failStreak++;
    // a model that never loaded is the file's fault: a restart would fail the same way
    const restarting = this.everReady && this.failStreak <= (this.opts.maxRestarts ?? 5);
    this.message = `Planner failed: ${file ? `${file}: ` : ''}${reason}${restarting ? ' (restarting)' : ' (gave up: the reactor stands idle)'}`;
    this.emit('failure', { reason, file, restarting });
    if (restarting) {
      this.restarts++;
      // failing again and again without a plan in between: back off
      setTimeout(() => !this.disposed && this.start(), this.failStreak > 2 ? 1000 * this.failStreak : 0);
    } else this.dropSpare();
  }
}

function keep(list: number[], v: number): void {
  list.push(v);
  if (list.length > KEEP) list.shift();
}
