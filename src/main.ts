/**
 * Page entry: loads the model files, starts physics, builds the scene, wires the
 * actor sources (mouse/keyboard puppet, WebXR / emulated headset, actor clips,
 * API-pinned pose) to the physics worker, runs the planner on the simulated
 * state (src/planner/reaction.ts), and exposes window.humanx.
 *
 * Query flags: ?models=/some/folder/ loads humanoid.xml + skeleton.json from
 * another folder (tests point it at public/test-fixtures/); ?planner=/folder/
 * loads planner.onnx, planner.json, prompts.json and text-encoder/ from another
 * folder (default: the models folder); ?xr=emulate installs the IWER emulated
 * Quest 3 (&devui=0 leaves out its desktop controls); ?timescale=0.5 runs the
 * whole page (physics, actor, planner's deadlines) at half speed, for machines too
 * slow for real time (a software-rendered headless browser on 2 cores).
 */

import './ui/ui.css';
import * as THREE from 'three';
import { fetchModelFiles, fetchPolicyFiles, PhysicsClient, PhysicsLoadError, type PolicyStatus } from './physics/client';
import { FileError } from './core/errors';
import { POSE } from './core/protocol';
import { parseBodyGeoms, type GeomSpec } from './scene/geoms';
import { Character } from './scene/character';
import { Stage } from './scene/stage';
import { type ActorPose, bodyPoses, copyPose, jointPositions, restPose } from './actor/pose';
import type { ActorSource } from './actor/source';
import { Puppet } from './actor/puppet';
import { XRSource } from './actor/xr-source';
import { bindMouseKeyboard } from './actor/mouse';
import { GESTURES } from './actor/gestures';
import { XRSessions, type Mode } from './xr/session';
import { Hud } from './ui/hud';
import { createHelp } from './ui/help';
import { Notices, showErrorPanel } from './ui/notices';
import type { HumanxApi, HumanxState, HumanxStats, Quat, Vec3 } from './api/humanx';
import { FrameStats } from './ui/frame-stats';
import { ReactionControls } from './ui/controls';
import { Reaction } from './planner/reaction';
import { ClipDeck } from './playback/deck';

const params = new URLSearchParams(location.search);
const app = document.getElementById('app')!;
const errors: string[] = [];
window.addEventListener('error', (e) => errors.push(`error: ${e.message}`));
// Library errors often only reach the console; keep them for state().errors too.
const consoleError = console.error.bind(console);
console.error = (...args: unknown[]) => {
  errors.push(`console: ${args.map(String).join(' ')}`);
  consoleError(...args);
};
window.addEventListener('unhandledrejection', (e) => errors.push(`unhandled rejection: ${(e.reason as Error)?.message ?? e.reason}`));

let resolveReady!: () => void, rejectReady!: (e: Error) => void;
const ready = new Promise<void>((res, rej) => ((resolveReady = res), (rejectReady = rej)));
// Tests await ready; a rejection here is shown in the error panel, not an unhandled one.
ready.catch(() => undefined);

function fatal(e: unknown): void {
  const err = e as Error;
  const file = e instanceof FileError ? e.file : null;
  const reason = e instanceof FileError ? e.problem : err?.message ?? String(e);
  errors.push(file ? `${file}: ${reason}` : reason);
  showErrorPanel(document.body, 'Human-X could not start', file, reason);
  rejectReady(err instanceof Error ? err : new Error(String(e)));
}

/** Where the eyes sit relative to the head joint: the front of the head geom. */
function eyeFromHead(geoms: GeomSpec[]): THREE.Vector3 {
  const g = geoms[0];
  if (!g) return new THREE.Vector3();
  const c = g.type === 'capsule' ? new THREE.Vector3(...g.from).add(new THREE.Vector3(...g.to)).multiplyScalar(0.5) : new THREE.Vector3(...g.pos);
  const r = g.type === 'box' ? g.halfSize[2] : g.radius;
  return c.add(new THREE.Vector3(0, 0, 0.8 * r));
}

async function boot(): Promise<void> {
  const stage = new Stage(app);
  const notices = new Notices(document.body);
  const base = params.get('models') ?? `${import.meta.env.BASE_URL}models/`;
  const files = await fetchModelFiles(base);
  // Without a usable policy the page still runs: PD tracking with the root assist, and says so.
  let policyNotice = '';
  if (params.get('policy') !== 'off') {
    try {
      files.policy = await fetchPolicyFiles(params.get('policy') ?? base);
    } catch (e) {
      policyNotice = `${e instanceof FileError ? `${e.file}: ${e.problem}` : String(e)}: PD tracking with the root assist instead`;
    }
  }
  const skel = files.skeleton;
  const geoms = parseBodyGeoms(files.xml, files.xmlFile, skel.bodyNames);
  const tracker = params.get('tracker');
  const asked = Number(params.get('timescale') ?? 1);
  const timeScale = asked > 0 && asked <= 1 ? asked : 1;
  const physics = await PhysicsClient.create({
    ...files, settings: { ...(tracker === 'pd' || tracker === 'policy' ? { tracker } : {}), timeScale },
  });
  let state = physics.read();
  for (const t0 = performance.now(); state.seq < 0; state = physics.read()) {
    if (performance.now() - t0 > 15_000) throw new PhysicsLoadError(files.xmlFile, 'physics published no state within 15 s');
    await new Promise((r) => setTimeout(r, 20));
  }

  const reactor = new Character('reactor', skel.bodyNames, geoms, 0xe07b39);
  const actor = new Character('actor', skel.bodyNames, geoms, 0x3f7fd0);
  stage.scene.add(reactor.root, actor.root);

  // The actor starts where the model file puts it (its first published mocap pose).
  const a0 = state.actorBodies;
  const startQ = new THREE.Quaternion(a0[4], a0[5], a0[6], a0[3]);
  const fwd = new THREE.Vector3(0, 0, 1).applyQuaternion(startQ);
  const start = { x: a0[0], z: a0[2], heading: Math.atan2(fwd.x, fwd.z) };
  const puppet = new Puppet(skel, start);
  stage.xrRig.position.set(start.x, 0, start.z);
  // WebXR users look down their local −Z; turn that into the actor's facing direction.
  stage.xrRig.rotation.y = start.heading + Math.PI;

  const hud = new Hud(document.body, physics.getSettings().assist, (v) => physics.setSettings({ assist: v }),
    physics.getSettings().tracker, (t) => physics.setSettings({ tracker: t }));
  if (policyNotice) notices.show(policyNotice, 'warn');
  if (timeScale !== asked) notices.show(`?timescale=${params.get('timescale')}: want a number in (0, 1]; running in real time`, 'warn');
  else if (timeScale !== 1) notices.show(`Running at ${timeScale}× real time (?timescale)`);
  createHelp(document.body);
  const headBody = skel.bodyNames.indexOf('head');
  const xr = await XRSessions.create(stage.renderer, stage.xrRig,
    { emulate: params.get('xr') === 'emulate', devui: params.get('devui') !== '0' },
    (m: Mode) => {
      // In the headset the actor's head would sit over the camera.
      if (headBody >= 0) actor.bodies[headBody].visible = m === 'desktop';
      if (m === 'desktop') {
        xrSource.end();
        notices.show('XR session ended: back to desktop controls');
      }
      else notices.show(m === 'xr' ? 'XR session started' : 'Emulated XR session started');
    });
  const xrSource = new XRSource({ renderer: stage.renderer, rig: stage.xrRig, hand: (s) => xr.hand(s), emulatedHead: () => xr.emulatedHead() },
    puppet, eyeFromHead(geoms.get('head') ?? []));

  let fixed: ActorPose | null = null;
  const fixedSource: ActorSource = { kind: 'fixed', update: (_dt, pose) => fixed && copyPose(fixed, pose) };
  const deck = new ClipDeck(skel, `${import.meta.env.BASE_URL}clips/`, () => state.reactorJoints, () => physics.read().simTime);
  const source = (): ActorSource => (stage.renderer.xr.isPresenting ? xrSource : fixed ? fixedSource : deck.player ?? puppet);
  /** the puppet (mouse, keys, walkTo…) takes the actor back */
  const drive = () => {
    fixed = null;
    deck.stop();
  };

  const reaction = new Reaction({
    base: params.get('planner') ?? base, skeleton: skel, physics,
    onError: (title, file, reason) => {
      errors.push(file ? `${file}: ${reason}` : reason);
      showErrorPanel(document.body, title, file, reason, {
        soft: true, hint: 'Export the planner with `humanx export` into public/models (or check the ?planner= folder) and reload; the rest of the page keeps running.',
      });
    },
    onNotice: (text, kind) => notices.show(text, kind),
  });
  const controls = new ReactionControls(document.body, reaction, deck, notices, () => (fixed = null));

  const { marker } = bindMouseKeyboard(stage.renderer.domElement, stage.camera, stage.floor, actor, puppet, {
    onDrive: drive,
    onKey: (k) => {
      if (k === 'f' || k === 'F') frameBoth();
      else if (k === 'r' || k === 'R') physics.resetReactor();
    },
  });
  stage.scene.add(marker);

  physics.on('reset', (e) => notices.show(`Reactor reset (${e.reason})`, 'warn'));
  physics.on('restart', (e) => notices.show(`Physics worker stopped (${e.reason}); restarting…`, 'warn'));
  physics.on('ready', (e) => e.restarts > 0 && notices.show(`Physics resumed (restart ${e.restarts})`));
  physics.on('error', (e) => fatal(e));
  const showPolicy = (p: PolicyStatus) => {
    if (p.state === 'ready')
      notices.show(physics.getSettings().tracker === 'policy'
        ? 'Tracking policy loaded: the reactor balances itself, no root assist'
        : 'Tracking policy loaded: switch the HUD\'s tracker to "policy" to let it drive (no root assist)');
    else if (p.state === 'error') notices.show(`${p.file}: ${p.reason}: PD tracking with the root assist instead`, 'warn');
  };
  showPolicy(physics.policy); // the first worker reports its policy before create() resolves
  physics.on('policy', showPolicy);

  const pose = restPose(skel);
  const actorJoints = new Float64Array(skel.nJoints * 3);
  const actorBodies = new Float64Array(skel.nBodies * POSE);
  const frameStats = new FrameStats();
  let lastStep = -1;
  let last = performance.now();
  let hudAt = 0;

  const finite = (a: ArrayLike<number>) => {
    for (let i = 0; i < a.length; i++) if (!Number.isFinite(a[i])) return false;
    return true;
  };
  const frameBoth = () => {
    const pts: THREE.Vector3[] = [];
    for (const arr of [state.reactorJoints, actorJoints]) for (let j = 0; j < skel.nJoints; j++) pts.push(new THREE.Vector3(arr[3 * j], arr[3 * j + 1], arr[3 * j + 2]));
    stage.frame(pts);
  };

  // The actor moves on its own clock at the control rate, not per rendered frame: where frames are
  // slow (a weak GPU; headless Chromium renders 1–2 fps on a busy 2-core box) the physics and the
  // planner still see a person moving at real speed, not one that jumps once a second in slow motion.
  // It runs at the physics' time scale, so a slowed-down page slows the person down with it.
  let actorMs = 0; // the actor clock's main-thread time since the last frame, counted into that frame's
  const moveActor = () => {
    const t0 = performance.now();
    const dt = Math.min(0.1, (t0 - last) / 1000) * physics.getSettings().timeScale;
    last = t0;
    source().update(dt, pose);
    jointPositions(skel, pose, actorJoints);
    bodyPoses(skel, pose, actorJoints, actorBodies);
    physics.setActorPoses(actorBodies);
    actorMs += performance.now() - t0;
  };

  const tick = () => {
    const t0 = performance.now();
    if (stage.renderer.xr.isPresenting) xrSource.sample(); // the viewer pose is only readable inside an XR frame
    state = physics.read();
    if (finite(state.reactorBodies)) reactor.setPoses(state.reactorBodies);
    actor.setPoses(actorBodies);
    marker.visible = !!puppet.target && source() === puppet;
    if (state.controlStep !== lastStep) {
      lastStep = state.controlStep;
      frameStats.physics(state.physicsMs, state.simTime);
    }
    if (t0 - hudAt > 250) {
      hudAt = t0;
      hud.update({
        fps: frameStats.fps(), frameMs: frameStats.meanJsMs(), physicsMs: state.physicsMs, simTime: state.simTime,
        contactsReactorActor: state.contactsReactorActor, contactsReactorFloor: state.contactsReactorFloor,
        resets: state.resetCount, restarts: physics.restarts, mode: xr.mode,
        tracking: state.policyActive ? `policy ${state.policyMs.toFixed(2)} ms` : physics.getSettings().tracker === 'policy' && physics.policy.state === 'loading' ? 'PD + assist (policy loading)' : 'PD + assist',
      });
      const pi = reaction.info();
      hud.updatePlanner({ msP50: pi.msP50, msP95: pi.msP95, planAge: pi.planAge, steps: pi.steps, stride: pi.stride, mode: pi.mode });
      controls.refresh();
    }
    stage.render();
    frameStats.frame(t0, performance.now() - t0 + actorMs);
    actorMs = 0;
  };

  puppet.update(0, pose);
  jointPositions(skel, pose, actorJoints);
  frameBoth();
  stage.renderer.setAnimationLoop(tick);
  setInterval(moveActor, 1000 / skel.fps);

  const vec = (a: ArrayLike<number>, o: number): Vec3 => [a[o], a[o + 1], a[o + 2]];
  const character = (joints: ArrayLike<number>, bodies: ArrayLike<number>) => ({
    joints: Array.from({ length: skel.nJoints }, (_, j) => vec(joints, 3 * j)),
    bodies: Array.from({ length: skel.nBodies }, (_, b) => ({
      pos: vec(bodies, b * POSE),
      quat: [bodies[b * POSE + 3], bodies[b * POSE + 4], bodies[b * POSE + 5], bodies[b * POSE + 6]] as Quat,
    })),
  });

  const api: HumanxApi = {
    ready, version: 1,
    state: (): HumanxState => ({
      mode: xr.mode,
      actorSource: source().kind,
      simTime: state.simTime, controlStep: state.controlStep, controlRate: skel.fps, physicsMs: state.physicsMs,
      fps: frameStats.fps(), frameMs: frameStats.meanIntervalMs(), jsMs: frameStats.meanJsMs(),
      contacts: { reactorActor: state.contactsReactorActor, reactorFloor: state.contactsReactorFloor },
      resetCount: state.resetCount, workerRestarts: physics.restarts,
      tracker: { active: state.policyActive ? 'policy' : 'pd', policyMs: state.policyMs, assistForce: state.assistForce },
      reactor: character(state.reactorJoints, state.reactorBodies),
      actor: character(actorJoints, actorBodies),
      finite: finite(state.reactorBodies) && finite(state.reactorJoints) && finite(actorBodies),
      xrHead: stage.renderer.xr.isPresenting
        ? { pos: xrSource.eye.pos.toArray() as Vec3, quat: [xrSource.eye.rot.w, xrSource.eye.rot.x, xrSource.eye.rot.y, xrSource.eye.rot.z] }
        : null,
      gesture: puppet.gestureName,
      walkTarget: puppet.target ? [puppet.target.x, puppet.target.z] : null,
      prompt: reaction.prompt().text,
      promptState: reaction.prompt(),
      planner: reaction.info(),
      clip: source() === deck.player ? deck.info() : null,
      errors: [...errors],
      notices: notices.log.map((n) => n.text),
    }),
    stats: (reset = false): HumanxStats => frameStats.snapshot(reset),
    walkTo: (x, z) => {
      drive();
      puppet.walkTo(x, z);
    },
    setHandTarget: (side, pos) => {
      drive();
      puppet.setHand(side, pos ? new THREE.Vector3(...pos) : null);
    },
    playGesture: (name) => {
      drive();
      puppet.playGesture(name);
    },
    gestures: () => Object.keys(GESTURES),
    setPose: ({ root, rotations }) => {
      if (rotations.length !== skel.nJoints) throw new Error(`setPose: expected ${skel.nJoints} rotations, got ${rotations.length}`);
      const p = restPose(skel);
      p.root.set(...root);
      rotations.forEach(([w, x, y, z], i) => p.rot[i].set(x, y, z, w).normalize());
      deck.stop();
      fixed = p;
    },
    setPrompt: (text) => controls.setPrompt(String(text)),
    presets: () => reaction.presets.map((p) => p.text),
    plan: () => reaction.planState(),
    plannerStats: (reset = false) => reaction.stats(reset),
    setPlannerSettings: (s) => reaction.planner?.setSettings(s),
    plannerSettings: () => reaction.planner?.getSettings() ?? null,
    clips: () => deck.entries.map((c) => c.name),
    playClip: (name, o) => controls.playClip(name, o?.loop),
    playClipText: (name, text, o) => controls.playClipText(name, text, o?.loop),
    stopClip: () => deck.stop(),
    setSettings: (s) => {
      physics.setSettings(s);
      if (s.assist !== undefined) hud.assist.value = String(s.assist);
      if (s.tracker !== undefined) hud.tracker.value = s.tracker;
    },
    policy: () => physics.policy,
    settings: () => physics.getSettings(),
    resetReactor: (where) => physics.resetReactor(where),
    enterXR: () => xr.enter(),
    exitXR: () => xr.exit(),
    setHeadPose: (pos, quat) => xr.setHeadPose(pos, quat),
    setControllerPose: (side, pos, quat) => xr.setControllerPose(side, pos, quat),
    screenPoint: (pos) => {
      const v = new THREE.Vector3(...pos).project(stage.camera);
      const r = stage.renderer.domElement.getBoundingClientRect();
      return [r.left + ((v.x + 1) / 2) * r.width, r.top + ((1 - v.y) / 2) * r.height];
    },
    crashPhysicsWorker: (mode) => physics.debugCrash(mode),
    injectNaN: () => physics.debugNaN(),
    crashPlannerWorker: (mode = 'kill') => reaction.planner?.debugCrash(mode),
  };
  Object.assign(window.humanx, api);
  resolveReady();
}

// Until boot finishes only `ready` is there; it rejects if loading fails.
window.humanx = { ready } as HumanxApi;
boot().catch(fatal);
