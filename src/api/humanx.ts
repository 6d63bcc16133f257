/**
 * `window.humanx`: the page's automation API, used by the e2e tests and the
 * benchmark (and handy from the console). Everything here goes through the
 * same objects the mouse, keyboard and headset use. See src/api/README.md.
 */

import type { Side } from '../actor/body';
import type { Mode } from '../xr/session';
import type { PhysicsSettings, Tracker } from '../core/protocol';
import type { PolicyStatus } from '../physics/client';
import type { PlannerSettings } from '../planner/client';
import type { PlanSamples, ReactionMode } from '../planner/reaction';
import type { ClipInfo } from '../playback/deck';

export type Vec3 = [number, number, number];
/** w, x, y, z */
export type Quat = [number, number, number, number];

export interface CharacterState {
  /** 22 joint positions, Y-up world metres, skeleton order */
  joints: Vec3[];
  /** 24 body poses (joints, then hands): position + quaternion w,x,y,z */
  bodies: { pos: Vec3; quat: Quat }[];
}

export interface HumanxState {
  mode: Mode;
  /** which actor source drives the actor now */
  actorSource: 'puppet' | 'xr' | 'fixed' | 'clip';
  simTime: number;
  controlStep: number;
  /** physics control steps per simulated second (skeleton.json fps) */
  controlRate: number;
  /** ms the worker spent on the last control step */
  physicsMs: number;
  fps: number;
  /** mean wall ms between frames, last second */
  frameMs: number;
  /** mean main-thread JS ms inside the frame callback, last second */
  jsMs: number;
  contacts: { reactorActor: number; reactorFloor: number };
  resetCount: number;
  workerRestarts: number;
  /** what tracked the last control step: the policy (no assist) or PD + root assist */
  tracker: { active: Tracker; policyMs: number; assistForce: number };
  reactor: CharacterState;
  actor: CharacterState;
  /** true when every reactor and actor number is finite */
  finite: boolean;
  /** the actor's world head (eye) pose in XR, else null */
  xrHead: { pos: Vec3; quat: Quat } | null;
  gesture: string | null;
  walkTarget: [number, number] | null;
  /** the prompt text set last ('' = unprompted) */
  prompt: string;
  promptState: PromptInfo;
  planner: PlannerInfo;
  /** the actor clip playing (or held at its end), null when another source drives the actor */
  clip: ClipInfo | null;
  /** console errors, uncaught exceptions, load failures, in order */
  errors: string[];
  /** transient notices shown so far (worker restarted, reactor reset, XR ended, …) */
  notices: string[];
}

export interface PromptInfo {
  text: string;
  /** where the embedding in use came from: none (unprompted), a preset (prompts.json) or the text encoder */
  source: 'none' | 'preset' | 'encoder';
  /** free text being encoded; the previous embedding stays in use meanwhile */
  pending: boolean;
  error: string | null;
  /** whether the text-encoder worker was started (only free text starts it) */
  encoderLoaded: boolean;
}

export interface PlannerInfo {
  /** loading → full | degraded; fallback while failed (reactor stands idle, restarting); unavailable: files would not load */
  mode: ReactionMode;
  backend: 'wasm' | 'webgpu' | null;
  /** DDIM steps and re-plan stride in use now (degradation lowers steps, then lengthens the stride) */
  steps: number | null;
  stride: number | null;
  restarts: number;
  /** a standby worker has the model loaded: a failed planner is replaced without a reload */
  standbyReady: boolean;
  plansMade: number;
  /** s since the followed plan's history ended; null without a plan */
  planAge: number | null;
  /** the last plan's timings: worker ms (encode, sample = DDIM, ik, total) and wall ms request → arrival */
  lastMs: { encode: number; sample: number; ik: number; total: number; wall: number } | null;
  /** recent plans' wall ms, p50 / p95 */
  msP50: number | null;
  msP95: number | null;
  /** the failure shown to the user, null while healthy */
  message: string | null;
  /** why the planner is unavailable (names the file) */
  error: string | null;
  /** share of the simulated body's displacement from its plan that the planner's latest history frame holds: 0 the plan where it was, 1 moved to the body (see src/planner/history.ts) */
  historySim: number;
}

/** The plan the reactor follows: both people's planned future, F frames of 22 joints (Y-up world). */
export interface PlanState {
  id: number;
  /** sim time of the last history frame; future frame i is at histEnd + (i + 1) / fps */
  histEnd: number;
  /** s since histEnd now */
  age: number;
  /** s between histEnd and the plan taking over */
  ageAtUse: number;
  steps: number;
  prompted: boolean;
  ms: { encode: number; sample: number; ik: number; total: number; wall: number };
  reactor: Vec3[][];
  actor: Vec3[][];
}

/** Samples collected since the last `stats(true)` (which starts a collection): one entry per observed control step / per frame. */
export interface HumanxStats {
  physicsMs: number[];
  simTime: [number, number];
  wallMs: number;
  frameJsMs: number[];
  frameIntervalMs: number[];
}

export interface HumanxApi {
  /** resolves when the models are loaded and physics has published its first state; rejects on a load error */
  ready: Promise<void>;
  version: 1;
  state(): HumanxState;
  stats(reset?: boolean): HumanxStats;
  /** walk the actor to floor point (x, z) with the procedural gait */
  walkTo(x: number, z: number): void;
  /** hold a wrist at a world point (null: let it hang) */
  setHandTarget(side: Side, pos: Vec3 | null): void;
  playGesture(name: string): void;
  gestures(): string[];
  /** pin the actor to a pose: pelvis position and 22 world joint rotations (w,x,y,z); walkTo/drag resumes puppeting */
  setPose(pose: { root: Vec3; rotations: Quat[] }): void;
  /** the reactor's prompt for the next plans ('' = unprompted); resolves once its embedding is in use (free text loads the encoder first) */
  setPrompt(text: string): Promise<void>;
  /** preset prompt texts (prompts.json), [] until loaded */
  presets(): string[];
  /** the plan being followed, or null */
  plan(): PlanState | null;
  /** per-plan samples since the last plannerStats(true) (which starts a collection) */
  plannerStats(reset?: boolean): PlanSamples;
  setPlannerSettings(s: Partial<PlannerSettings>): void;
  plannerSettings(): PlannerSettings | null;
  /** bundled actor clips (public/clips/index.json), [] until loaded */
  clips(): string[];
  /** play a bundled clip (by name) or a clip URL as the actor; resolves when it starts */
  playClip(nameOrUrl: string, opts?: { loop?: boolean }): Promise<ClipInfo>;
  /** play a clip given as the text of a motion file (what dropping the file does) */
  playClipText(name: string, text: string, opts?: { loop?: boolean }): ClipInfo;
  /** stop the clip: the puppet drives the actor again */
  stopClip(): void;
  /** physics settings, among them the root assist and the tracker ('policy' | 'pd') */
  setSettings(s: Partial<PhysicsSettings>): void;
  settings(): PhysicsSettings;
  /** the tracking policy: 'none' (no files), 'loading', 'ready' (+ policy.json's training record), 'error' */
  policy(): PolicyStatus;
  /** stands the reactor up again where it is, or 'home': where it stood when the page started, facing the same way */
  resetReactor(where?: 'here' | 'home'): void;
  /** XR: start/stop an immersive-vr session (the emulator, with ?xr=emulate) */
  enterXR(): Promise<void>;
  exitXR(): Promise<void>;
  /** emulator only: headset / controller pose in the XR local-floor space (user starts at the actor, facing the reactor) */
  setHeadPose(pos: Vec3, quat?: Quat): void;
  setControllerPose(side: Side, pos: Vec3, quat?: Quat): void;
  /** CSS pixel position (clientX, clientY) of a world point in the desktop camera, for real mouse events in tests */
  screenPoint(pos: Vec3): [number, number];
  /** fault injection */
  crashPhysicsWorker(mode?: 'throw' | 'hang'): void;
  /** 'kill': terminate the planner worker silently (found by the plan timeout); 'throw': an uncaught error in it */
  crashPlannerWorker(mode?: 'kill' | 'throw'): void;
  injectNaN(): void;
}

declare global {
  interface Window {
    humanx: HumanxApi;
  }
}
