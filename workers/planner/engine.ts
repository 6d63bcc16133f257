/**
 * The planner core (no Worker APIs, so Node tests run it directly): planner.onnx
 * in onnxruntime-web plus the sidecar's representation and DDIM loop, and the IK
 * that turns the reactor's planned joints into physics reference frames.
 *
 * plan(): world history of both people (H × 2 × J × 3) + prompt embedding →
 * world future of both (F × 2 × J × 3): the reactor part as reference frames,
 * the actor part (ŷ) kept with the plan.
 */

import * as ortWasm from 'onnxruntime-web';
import type { Skeleton } from '../../src/core/skeleton';
import { mix } from '../../src/planner/blend';
import { FootSteps } from '../../src/planner/footsteps';
import { PoseIk } from '../../src/planner/ik';
import { Representation } from '../../src/planner/representation';
import { ddimSample, gaussianNoise, type Denoiser } from '../../src/planner/sampler';
import type { PlannerSidecar } from '../../src/planner/sidecar';

export type { Backend } from '../../src/planner/protocol';
import type { Backend } from '../../src/planner/protocol';

type Ort = typeof ortWasm;

/**
 * onnxruntime for a backend. WebGPU needs its JSEP build (28 MB of WASM against the plain build's 14, vite.config.ts),
 * fetched only once the browser has given an adapter: headless and GPU-less browsers offer `navigator.gpu` without one.
 */
async function runtime(backend: Backend): Promise<Ort> {
  if (backend !== 'webgpu') return ortWasm;
  const gpu = (globalThis.navigator as { gpu?: { requestAdapter(): Promise<unknown> } } | undefined)?.gpu;
  if (!gpu || !(await gpu.requestAdapter())) throw new Error('no WebGPU adapter');
  return import('onnxruntime-web/webgpu');
}

export interface EngineOptions {
  model: Uint8Array;
  /** the URL or path the model came from, for error messages */
  modelFile: string;
  sidecar: PlannerSidecar;
  skeleton: Skeleton;
  /** WASM threads (needs crossOriginIsolated for > 1); set before the first session */
  threads?: number;
  /** backends to try, in order; the first that loads and runs is kept */
  backends?: Backend[];
}

export interface PlanRequest {
  /** H × 2 × J × 3 world positions, Y-up; person order of the sidecar (actor 0, reactor 1) */
  history: Float32Array | Float64Array;
  /** prompt embedding or null (unprompted) */
  text: Float32Array | null;
  steps: number;
  /** seed of the initial noise (replayable plans); or the noise itself */
  seed?: number;
  noise?: Float32Array;
}

export interface PlanResult {
  /** F × 2 × J × 3 world positions */
  future: Float64Array;
  /** F × (7 + nHinges) reactor reference frames */
  reference: Float64Array;
  steps: number;
  /** ms: features + noise, DDIM loop (all denoiser calls), recover + IK, total */
  ms: { encode: number; sample: number; ik: number; total: number };
}

/**
 * Lets the worker's other tasks (its heartbeat) run. onnxruntime's WASM run and the IK
 * are synchronous, and promise continuations never let a timer in, so a plan would
 * otherwise be one silent block. A message, unlike setTimeout(0), is not clamped to 4 ms.
 */
function yieldToTasks(): Promise<void> {
  return new Promise((resolve) => {
    const ch = new MessageChannel();
    ch.port1.onmessage = () => {
      ch.port1.close();
      resolve();
    };
    ch.port2.postMessage(null);
  });
}

/** how the IK solves legs and arms, which FootSteps must know to ground a foot where the IK will put it */
const LIMBS = { twoBoneLimbs: true };
/** IK frames solved between two yields */
const IK_CHUNK = 10;
/** hinge change (rad) between two solved frames beyond which the frame between is solved too */
const JUMP = 0.35;

export class PlanError extends Error {
  constructor(readonly file: string, readonly reason: string) {
    super(`${file}: ${reason}`);
    this.name = 'PlanError';
  }
}

export class PlannerEngine {
  readonly rep: Representation;
  private readonly ik: PoseIk;
  private readonly steps: FootSteps;
  private seed = 1;

  private constructor(
    readonly opts: EngineOptions,
    private readonly ort: Ort,
    private readonly session: ortWasm.InferenceSession,
    readonly backend: Backend,
  ) {
    this.rep = new Representation(opts.sidecar, opts.skeleton);
    this.ik = new PoseIk(opts.skeleton, LIMBS);
    this.steps = new FootSteps(opts.skeleton, LIMBS);
  }

  static async create(opts: EngineOptions): Promise<PlannerEngine> {
    const { sidecar: sc, skeleton } = opts;
    if (sc.fps !== skeleton.fps) throw new PlanError(sc.file, `fps ${sc.fps} differs from ${skeleton.file}'s ${skeleton.fps}`);
    const errors: string[] = [];
    for (const backend of opts.backends ?? ['wasm']) {
      try {
        const ort = await runtime(backend);
        if (opts.threads) ort.env.wasm.numThreads = opts.threads;
        const session = await ort.InferenceSession.create(opts.model, { executionProviders: [backend], graphOptimizationLevel: 'all' });
        const e = new PlannerEngine(opts, ort, session, backend);
        await e.check();
        return e;
      } catch (err) {
        errors.push(`${backend}: ${(err as Error).message}`);
      }
    }
    throw new PlanError(opts.modelFile, `cannot load the planner (${errors.join('; ')})`);
  }

  /** One denoiser call must give finite output of the sidecar's shape: a wrong model fails here, not mid-run. */
  private async check(): Promise<void> {
    const sc = this.opts.sidecar;
    const out = await this.denoise({
      x_t: new Float32Array(sc.future * sc.dim), history: new Float32Array(sc.history * sc.dim),
      timestep: new Float32Array([sc.T - 1]), text: new Float32Array(sc.textDim), text_mask: new Float32Array(1), batch: 1,
    });
    if (out.length !== sc.future * sc.dim) throw new Error(`output has ${out.length} values, the sidecar says ${sc.future}×${sc.dim}`);
    if (!out.every(Number.isFinite)) throw new Error('output is not finite');
  }

  readonly denoise: Denoiser = async ({ x_t, history, timestep, text, text_mask, batch }) => {
    const sc = this.opts.sidecar;
    const { Tensor } = this.ort;
    const out = await this.session.run({
      x_t: new Tensor('float32', x_t, [batch, sc.future, sc.dim]),
      history: new Tensor('float32', history, [batch, sc.history, sc.dim]),
      timestep: new Tensor('float32', timestep, [batch]),
      text: new Tensor('float32', text, [batch, sc.textDim]),
      text_mask: new Tensor('float32', text_mask, [batch]),
    });
    return out.x0.data as Float32Array;
  };

  async plan(req: PlanRequest): Promise<PlanResult> {
    const { sidecar: sc, skeleton } = this.opts;
    const rep = this.rep;
    const t0 = performance.now();
    if (req.history.length !== sc.history * rep.frameSize)
      throw new Error(`plan: history must be ${sc.history} frames × ${rep.frameSize} floats, got ${req.history.length}`);
    const tf = rep.transform(req.history, sc.history - 1);
    const hist = rep.normalise(rep.encode(req.history, sc.history, tf));
    const noise = req.noise ? req.noise.slice() : gaussianNoise(sc.future * sc.dim, req.seed ?? this.seed++);
    const t1 = performance.now();
    const denoise: Denoiser = async (feeds) => {
      const out = await this.denoise(feeds);
      await yieldToTasks();
      return out;
    };
    const z = await ddimSample(sc, denoise, { history: hist, text: req.text, noise, steps: req.steps });
    const t2 = performance.now();
    const future = rep.recover(rep.denormalise(z), sc.future, tf);
    rep.anchorReactor(future, req.history, sc.history);
    const reactor = sc.people.reactor * skeleton.nJoints * 3;
    // the planner's body on the floor, and its walks, which glide, on steps: a simulated body needs both; the IK's
    // input is a copy, `future` stays the planner's own posture, its next history (src/planner/footsteps.ts)
    const pose = this.steps.prepare(future, sc.future, req.history, sc.history, rep.frameSize, reactor);
    // IK on every other frame (and the last); a frame between is the mean of its neighbours'
    // angles (30 fps motion hardly bends in 1/15 s, and the IK is half the plan) unless they
    // differ by more than JUMP somewhere (the IK chose another twist there): then it is solved
    const F = sc.future, size = 7 + skeleton.nHinges, reference = new Float64Array(F * size);
    for (let t = 0; t < F; t += t === F - 2 ? 1 : 2) {
      if (t > 0 && t % IK_CHUNK === 0) await yieldToTasks();
      this.ik.solve(pose, reactor + t * rep.frameSize, reference, t * size);
    }
    for (let t = 1; t < F - 1; t += 2) {
      const a = (t - 1) * size, b = (t + 1) * size;
      let jump = 0;
      for (let k = 7; k < size; k++) jump = Math.max(jump, Math.abs(reference[a + k] - reference[b + k]));
      if (jump > JUMP) this.ik.solve(pose, reactor + t * rep.frameSize, reference, t * size);
      else mix(reference, a, reference, b, 0.5, reference, t * size, size);
    }
    const t3 = performance.now();
    return { future, reference, steps: req.steps, ms: { encode: t1 - t0, sample: t2 - t1, ik: t3 - t2, total: t3 - t0 } };
  }

  dispose(): void {
    void this.session.release();
  }
}
