/**
 * The page's closed loop: loads the planner (planner.onnx + planner.json) and the
 * preset prompts (prompts.json) from one folder, runs PlannerClient on the
 * physics state (the simulated reactor and the actor as the physics saw it) and
 * owns the prompt. Nothing here blocks the page: until the planner is up, or
 * when it could not be loaded, the reactor holds the physics' standing reference.
 *
 * The planner looks at the physics on its own timer (twice per control step),
 * not per rendered frame: where rendering is slow (a software-rendered headless
 * browser runs at a few fps) plans are still asked for on time.
 */

import type { PlannerInfo, PlanState, Vec3 } from '../api/humanx';
import type { PhysicsState } from '../core/protocol';
import type { Skeleton } from '../core/skeleton';
import { FileError } from '../core/errors';
import { fetchPlannerFiles, PlannerClient, type Plan, type PlannerMode, type ReferenceSink } from './client';
import { parsePresets, type Preset, type PromptState, Prompts } from './prompts';

export interface ReactionOptions {
  /** folder holding planner.onnx, planner.json, prompts.json and text-encoder/ */
  base: string;
  skeleton: Skeleton;
  physics: ReferenceSink;
  /** a file would not load or the planner gave up (title: what that means); the page keeps running */
  onError: (title: string, file: string | null, reason: string) => void;
  onNotice: (text: string, kind: 'info' | 'warn') => void;
}

/** Per-plan samples collected since the last stats(true), for the benchmark. */
export interface PlanSamples {
  /** request → arrival on the main thread, ms */
  wallMs: number[];
  /** worker ms: features + DDIM + IK */
  totalMs: number[];
  sampleMs: number[];
  ikMs: number[];
  /** sim s between the history's end and the plan taking over */
  ageAtUse: number[];
  steps: number[];
  /** sim seconds covered while collecting */
  simTime: [number, number];
}

export type ReactionMode = PlannerMode | 'unavailable';

export class Reaction {
  planner: PlannerClient | null = null;
  presets: Preset[] = [];
  mode: ReactionMode = 'loading';
  /** why the planner is unavailable, naming the file */
  error: string | null = null;
  /** resolves once the planner files are in (or known to be unusable) */
  readonly loaded: Promise<void>;
  private prompts: Prompts | null = null;
  private promptText = '';
  private promptError: string | null = null;
  private samples: PlanSamples | null = null;
  private simTime = 0;

  constructor(private readonly o: ReactionOptions) {
    this.loaded = this.load();
    setInterval(() => this.update(o.physics.read()), 1000 / (2 * o.skeleton.fps));
  }

  private async load(): Promise<void> {
    const { base, skeleton, physics } = this.o;
    let files;
    try {
      files = await fetchPlannerFiles(base);
    } catch (e) {
      const file = e instanceof FileError ? e.file : null, reason = e instanceof FileError ? e.problem : String((e as Error)?.message ?? e);
      return this.unavailable(file, reason);
    }
    const planner = (this.planner = new PlannerClient({ ...files, skeleton, physics, threads: threads(), backends: backends() }));
    planner.on('failure', (e) => {
      if (!e.restarting) this.unavailable(e.file, e.reason);
      else this.o.onNotice(planner.message ?? 'Planner failed', 'warn');
    });
    planner.on('ready', (e) => e.restarts > 0 && this.o.onNotice(`Planner resumed (restart ${e.restarts})`, 'info'));
    planner.on('plan', (p) => this.collect(p));
    // presets are a convenience: without prompts.json the planner still runs unprompted
    const presetsFile = `${base}prompts.json`;
    try {
      const res = await fetch(presetsFile);
      if (!res.ok) throw new Error(`HTTP ${res.status} ${res.statusText}`);
      this.presets = parsePresets(await res.json(), presetsFile, files.sidecar.textDim);
    } catch (e) {
      const reason = (e as Error).message.replace(`${presetsFile}: `, '');
      this.o.onError('The preset prompts are unavailable (free text still works)', presetsFile, reason);
    }
    this.prompts = new Prompts(this.presets, (emb) => planner.setText(emb), `${base}text-encoder/`);
    if (this.promptText) await this.setPrompt(this.promptText).catch(() => undefined);
  }

  private unavailable(file: string | null, reason: string): void {
    this.mode = 'unavailable';
    this.error = file ? `${file}: ${reason}` : reason;
    this.o.onError('The planner is unavailable: the reactor stands idle', file, reason);
  }

  private update(s: PhysicsState): void {
    this.simTime = s.simTime;
    const p = this.planner;
    if (!p) return;
    p.update(s);
    if (this.mode !== 'unavailable') this.mode = p.mode;
  }

  /**
   * The prompt for the next plans ('' = unprompted). Presets use their stored
   * embedding; other text starts the text encoder on first use. Resolves once the
   * prompt's embedding is in use (or, before the planner loaded, once it is stored).
   */
  async setPrompt(text: string): Promise<void> {
    this.promptText = text;
    this.promptError = null;
    if (!this.prompts) return;
    try {
      await this.prompts.set(text);
    } catch (e) {
      this.promptError = (e as Error).message;
      throw e;
    }
  }

  prompt(): PromptState & { encoderLoaded: boolean } {
    const waiting = this.promptText.trim() !== '' && this.mode === 'loading';
    const s = this.prompts?.state ?? { text: this.promptText.trim(), source: 'none', pending: waiting, error: null };
    return { ...s, error: s.error ?? this.promptError, encoderLoaded: this.prompts?.encoderLoaded ?? false };
  }

  /** The plan the reactor follows now, or null. */
  get plan(): Plan | null {
    return this.planner?.plan ?? null;
  }

  /** p50 / p95 of the recent plans' wall ms (request to arrival). */
  recentMs(): { p50: number; p95: number } | null {
    const a = this.planner?.planMs;
    return a && a.length ? { p50: pct(a, 50), p95: pct(a, 95) } : null;
  }

  /** The planner's figures for the automation API. */
  info(): PlannerInfo {
    const p = this.planner, plan = this.plan, ms = this.recentMs();
    return {
      mode: this.mode, backend: p?.backend ?? null, steps: p?.steps ?? null, stride: p?.stride ?? null, restarts: p?.restarts ?? 0,
      standbyReady: p?.standbyReady ?? false, plansMade: p?.plansMade ?? 0, planAge: p?.planAge() ?? null, lastMs: plan ? { ...plan.ms } : null,
      msP50: ms?.p50 ?? null, msP95: ms?.p95 ?? null, message: p?.message ?? null, error: this.error,
      historySim: p?.simWeight ?? 1,
    };
  }

  /** The followed plan with both people's future as joint lists. */
  planState(): PlanState | null {
    const p = this.planner, plan = this.plan;
    if (!p || !plan) return null;
    const { future } = plan, J = this.o.skeleton.nJoints, F = p.sidecar.future, people = p.sidecar.people;
    const person = (k: number): Vec3[][] =>
      Array.from({ length: F }, (_, t) => Array.from({ length: J }, (_, j) => {
        const o = ((t * 2 + k) * J + j) * 3;
        return [future[o], future[o + 1], future[o + 2]] as Vec3;
      }));
    return {
      id: plan.id, histEnd: plan.histEnd, age: this.simTime - plan.histEnd, ageAtUse: plan.ageAtUse, steps: plan.steps,
      prompted: plan.prompted, ms: { ...plan.ms }, reactor: person(people.reactor), actor: person(people.actor),
    };
  }

  /** Samples since the last call with reset (reset: start a new collection). */
  stats(reset = false): PlanSamples {
    const s = this.samples ?? emptySamples();
    if (reset) this.samples = { ...emptySamples(), simTime: [this.simTime, this.simTime] };
    return s;
  }

  private collect(p: Plan): void {
    const s = this.samples;
    if (!s) return;
    s.wallMs.push(p.ms.wall);
    s.totalMs.push(p.ms.total);
    s.sampleMs.push(p.ms.sample);
    s.ikMs.push(p.ms.ik);
    s.ageAtUse.push(p.ageAtUse);
    s.steps.push(p.steps);
    s.simTime[1] = this.simTime;
  }
}

const emptySamples = (): PlanSamples => ({ wallMs: [], totalMs: [], sampleMs: [], ikMs: [], ageAtUse: [], steps: [], simTime: [NaN, NaN] });

function pct(a: readonly number[], p: number): number {
  const s = [...a].sort((x, y) => x - y);
  return s[Math.min(s.length - 1, Math.floor((p / 100) * s.length))];
}

/**
 * WASM threads for the planner: the physics worker and the main thread already
 * want a core each, so a second planner thread pays only on 4+ cores (and needs
 * cross-origin isolation).
 */
function threads(): number {
  return globalThis.crossOriginIsolated && navigator.hardwareConcurrency >= 4 ? 2 : 1;
}

/** WebGPU is tried when the browser offers it; the worker keeps whichever is faster. WASM always works. */
function backends(): ('webgpu' | 'wasm')[] {
  return 'gpu' in navigator ? ['webgpu', 'wasm'] : ['wasm'];
}
