/**
 * The physics core: MuJoCo WASM simulating the reactor (PD position actuators
 * toward a reference) and the actor (mocap bodies), with a bounded root assist
 * and fault resets. No Worker APIs here, so Node tests and benchmarks use it
 * directly; workers/physics/worker.ts is a thin message shell around it.
 *
 * Everything crossing this class's API is Y-up (src/core/axes.ts converts);
 * everything inside MuJoCo is Z-up.
 */

import type { MainModule, MjData, MjModel } from 'mujoco';
import { fromMujoco, quatFromMujoco, quatToMujoco, toMujoco } from '../../src/core/axes';
import { forwardKinematics } from '../../src/core/fk';
import {
  DEFAULT_SETTINGS, POSE, SCALAR, referenceFrameSize, reactorStateSize,
  type PhysicsSettings, type StateLayout,
} from '../../src/core/protocol';
import type { Skeleton } from '../../src/core/skeleton';
import { createPolicyInputs, type PolicyInputs, type PolicySpec } from './policy';

/** A model that does not load: the file and MuJoCo's (or our consistency check's) reason. */
export class ModelError extends Error {
  constructor(readonly file: string, readonly reason: string) {
    super(`${file}: ${reason}`);
    this.name = 'ModelError';
  }
}

/** Explosion thresholds: far beyond anything a person does, well before MuJoCo's own 1e10 guard. */
const MAX_QVEL = 200; // rad/s or m/s
const MAX_QACC = 1e6; // rad/s² or m/s²
/** rad: the most a PD target is moved off its reference (see finishStep); a 5 rad/s swing leads it this much */
const MAX_PD_OFFSET = 0.5;
/** A reactor fallen (head below the policy's fall line) this long is stood up again, s. */
const FALLEN_RESET_S = 1;
/** m: the idle reference follows a reactor pushed further than this from it (see idleAnchor) */
const IDLE_LEASH = 0.25;

/**
 * Root-assist spring–damper, expressed as natural frequency (rad/s) and damping
 * ratio on the whole body's mass (position) and on its inertia about the feet
 * (orientation, ≈ mass · (height/2)²), so the assist scales with body size.
 */
const ASSIST_POS_OMEGA = 6;
const ASSIST_ROT_OMEGA = 8;
const ASSIST_ZETA = 1;

export interface StepResult {
  /** wall ms of this control step */
  ms: number;
  /** set when the reactor was reset during this step */
  reset?: string;
}

type Vec3 = [number, number, number];

export interface Actuators {
  names: string[];
  kp: number[];
  ctrlRange: number[][];
}

export class Simulation {
  readonly timestep: number;
  readonly substeps: number;
  readonly controlDt: number;
  /** simulated time, s (our own clock: MuJoCo zeroes d.time when it resets itself) */
  simTime = 0;
  controlStep = 0;
  resetCount = 0;
  settings: PhysicsSettings = { ...DEFAULT_SETTINGS };
  /** per last control step, for the published state */
  assistForce = 0;
  assistTorque = 0;
  contactsReactorActor = 0;
  contactsReactorFloor = 0;
  lastMs = 0;
  /** the last control step ran the policy's actions; the policy's ms in it (set by its caller) */
  policyActive = false;
  policyMs = 0;

  private readonly nH: number;
  private readonly rootQpos: number;
  private readonly rootDof: number;
  private readonly hingeQpos: Int32Array;
  private readonly hingeDof: Int32Array;
  private readonly hingeAct: Int32Array;
  /** s: per hinge, how far its PD target leads the reference (kd / kp; see finishStep) */
  private readonly pdLead: Float64Array;
  /** per hinge: 1 / kp where the PD target carries the gravity torque (the upper body), else 0 */
  private readonly pdGravity: Float64Array;
  private readonly reactorBody: Int32Array;
  private readonly actorBody: Int32Array;
  private readonly actorMocap: Int32Array;
  private readonly pelvis: number;
  /** the reactor's head body (the fall line is on its height) */
  private readonly headBody: number;
  /** per geom: 1 floor, 2 reactor, 3 actor, 0 other */
  private readonly geomOwner: Int8Array;
  private readonly floorHalfSize: number;
  /** the pelvis's local forward axis in MuJoCo, from the Y-up definition (person faces +Z) */
  private readonly forward: Vec3 = [0, 0, 0];
  /** pelvis height standing in the default pose, feet where the rest pose has them */
  private readonly standHeight: number;
  private readonly kpPos: number;
  private readonly kdPos: number;
  private readonly kpRot: number;
  /** 1/s: the rate at which the assist removes angular momentum (kd / I of the spring–damper) */
  private readonly rotDampRate: number;

  /** queued reference frames (Y-up), frame i at time refT0 + i / fps */
  private ref = new Float64Array(0);
  private refT0 = 0;
  private readonly refSize: number;
  private readonly target: Float64Array;
  /** the reference at the start of this control step, for its velocity */
  private readonly targetBefore: Float64Array;
  /** the reference one control step after `target` (held at the queue's end): the policy's lead */
  private readonly targetAfter: Float64Array;
  /** the reference root's velocity over this control step (MuJoCo frame), what the assist's damper tracks */
  private readonly refVel: Vec3 = [0, 0, 0];
  private hasReference = false;
  private hadReference = false;
  private readonly actor: Float64Array;
  private actorSet = false;
  /** the plan's actor part ŷ: frames × nJoints × 3, Y-up, frame 0 at sim time actorPlanT0 */
  private actorPlan = new Float64Array(0);
  private actorPlanT0 = 0;
  /** pelvis ground position (MuJoCo x, y) and heading at the start of the last good control step */
  private readonly lastGround: Vec3 = [0, 0, 0];
  /** where the reactor stood when the page started (ground x, y, heading) */
  private readonly home: Vec3 = [0, 0, 0];
  /** with a policy attached: its inputs, kept current by beginStep, and a scratch MjData for the reference's FK */
  private policy: { spec: PolicySpec; inputs: PolicyInputs; fk: MjData; frame: Float64Array; primed: boolean; shift: Float64Array } | null = null;
  /** per MuJoCo actuator id: the hinge (skeleton dof index) it drives */
  private readonly actHinge: Int32Array;
  /** the start of the control step begun by beginStep (performance.now()) */
  private stepStart = 0;
  /** sim seconds the head has been below the policy's fall line */
  private fallenFor = 0;
  /**
   * Where the idle reference stands (MuJoCo x, y, heading): fixed in the world like the
   * training references, set where the reactor was stood up or where its last reference
   * ended, and dragged along when a push carries the reactor more than IDLE_LEASH away.
   */
  private readonly idleAnchor: Vec3 = [0, 0, 0];

  private constructor(
    private readonly mj: MainModule,
    private readonly model: MjModel,
    private readonly data: MjData,
    readonly skeleton: Skeleton,
    xmlFile: string,
  ) {
    const s = skeleton, m = model;
    const id = (type: number, name: string, what: string): number => {
      const i = mj.mj_name2id(m, type, name);
      if (i < 0) throw new ModelError(xmlFile, `no ${what} "${name}", which ${s.file} lists`);
      return i;
    };
    const OBJ = mj.mjtObj;
    this.timestep = m.opt.timestep;
    this.substeps = Math.round(1 / (s.fps * this.timestep));
    if (Math.abs(this.substeps * this.timestep * s.fps - 1) > 1e-6)
      throw new ModelError(xmlFile, `timestep ${this.timestep} does not divide the ${s.fps} fps control period of ${s.file}`);
    this.controlDt = this.substeps * this.timestep;
    this.nH = s.nHinges;
    this.refSize = referenceFrameSize(s.nHinges);
    this.target = new Float64Array(this.refSize);
    this.targetBefore = new Float64Array(this.refSize);
    this.targetAfter = new Float64Array(this.refSize);
    this.actor = new Float64Array(s.nBodies * POSE);

    const root = id(OBJ.mjOBJ_JOINT.value, 'root', 'free joint');
    this.rootQpos = m.jnt_qposadr[root];
    this.rootDof = m.jnt_dofadr[root];
    this.hingeQpos = new Int32Array(this.nH);
    this.hingeDof = new Int32Array(this.nH);
    this.hingeAct = new Int32Array(this.nH);
    s.dofNames.forEach((n, k) => {
      const j = id(OBJ.mjOBJ_JOINT.value, n, 'joint');
      this.hingeQpos[k] = m.jnt_qposadr[j];
      this.hingeDof[k] = m.jnt_dofadr[j];
      this.hingeAct[k] = id(OBJ.mjOBJ_ACTUATOR.value, n, 'actuator');
    });
    if (m.nu !== this.nH) throw new ModelError(xmlFile, `${m.nu} actuators, ${s.file} has ${this.nH} hinges`);
    // kd / kp of each hinge's PD, from the model's joint damping and position-actuator gain
    this.pdLead = Float64Array.from(this.hingeAct, (a, k) => m.dof_damping[this.hingeDof[k]] / (m.actuator_gainprm[10 * a] || Infinity));
    // 1 / kp on the upper body's hinges (joints with no foot below them), 0 on the legs
    const feet = (s.keyJoints.feet ?? []).map((n) => s.jointNames.indexOf(n));
    const aboveFoot = new Set<number>();
    for (let f of feet) for (; f > 0; f = s.parents[f]) aboveFoot.add(f);
    this.pdGravity = Float64Array.from(this.hingeAct, (a, k) => (aboveFoot.has(1 + Math.floor(k / 3)) ? 0 : 1 / (m.actuator_gainprm[10 * a] || Infinity)));
    this.actHinge = new Int32Array(m.nu);
    this.hingeAct.forEach((a, k) => (this.actHinge[a] = k));
    this.reactorBody = Int32Array.from(s.bodyNames, (n) => id(OBJ.mjOBJ_BODY.value, n, 'body'));
    this.actorBody = Int32Array.from(s.actorBodyNames, (n) => id(OBJ.mjOBJ_BODY.value, n, 'actor body'));
    this.actorMocap = Int32Array.from(this.actorBody, (b, i) => {
      const mid = m.body_mocapid[b];
      if (mid < 0) throw new ModelError(xmlFile, `actor body "${s.actorBodyNames[i]}" is not a mocap body`);
      return mid;
    });
    this.pelvis = this.reactorBody[0];
    this.headBody = this.reactorBody[Math.max(0, s.jointNames.indexOf('head'))];
    const floor = id(OBJ.mjOBJ_GEOM.value, 'floor', 'geom');
    this.floorHalfSize = Math.min(m.geom_size[3 * floor], m.geom_size[3 * floor + 1]);
    const isActor = new Set(this.actorBody);
    this.geomOwner = new Int8Array(m.ngeom);
    for (let g = 0; g < m.ngeom; g++) {
      const b = m.geom_bodyid[g];
      this.geomOwner[g] = g === floor ? 1 : m.body_rootid[b] === this.pelvis ? 2 : isActor.has(b) ? 3 : 0;
    }

    toMujoco([0, 0, 1], 0, this.forward, 0);
    this.standHeight = this.defaultStandHeight();
    const inertia = s.mass * (s.height / 2) ** 2;
    this.kpPos = s.mass * ASSIST_POS_OMEGA ** 2;
    this.kdPos = 2 * ASSIST_ZETA * s.mass * ASSIST_POS_OMEGA;
    this.kpRot = inertia * ASSIST_ROT_OMEGA ** 2;
    this.rotDampRate = 2 * ASSIST_ZETA * ASSIST_ROT_OMEGA;

    const g0 = this.rootQpos;
    this.lastGround[0] = data.qpos[g0];
    this.lastGround[1] = data.qpos[g0 + 1];
    this.lastGround[2] = this.heading();
    this.home.splice(0, 3, ...this.lastGround);
    this.standAt(this.lastGround);
  }

  /**
   * Compiles the MJCF text with MuJoCo and checks it against the skeleton.
   * Throws ModelError naming `xmlFile` with MuJoCo's reason.
   */
  static load(mj: MainModule, xml: string, xmlFile: string, skeleton: Skeleton): Simulation {
    // A private directory per load: a restarted or second simulation never reads a stale file.
    const dir = `/humanx-${Math.random().toString(36).slice(2)}`;
    const path = `${dir}/${xmlFile.split('/').pop() || 'model.xml'}`;
    mj.FS.mkdir(dir);
    let model: MjModel;
    try {
      mj.FS.writeFile(path, xml);
      model = mj.MjModel.mj_loadXML(path);
    } catch (e) {
      throw new ModelError(xmlFile, mujocoReason(e));
    } finally {
      try {
        mj.FS.unlink(path);
      } catch { /* nothing was written */ }
      mj.FS.rmdir(dir);
    }
    const data = new mj.MjData(model);
    try {
      return new Simulation(mj, model, data, skeleton, xmlFile);
    } catch (e) {
      data.delete();
      model.delete();
      throw e;
    }
  }

  /** Frees the MuJoCo model and data. */
  delete(): void {
    this.detachPolicy();
    this.data.delete();
    this.model.delete();
  }

  setSettings(s: Partial<PhysicsSettings>): void {
    this.settings = { ...this.settings, ...s };
  }

  /**
   * Queues reference frames (n × referenceFrameSize, Y-up, skeleton fps).
   * t0: sim time of frames[0], default the next control step; replace: drop the queue first.
   */
  setReference(frames: Float64Array, t0: number | undefined, replace: boolean): void {
    if (frames.length % this.refSize !== 0) throw new Error(`reference frames must be a multiple of ${this.refSize} floats`);
    const period = 1 / this.skeleton.fps;
    if (replace || this.ref.length === 0) {
      this.ref = frames.slice();
      this.refT0 = t0 ?? this.simTime + this.controlDt;
      return;
    }
    // Append: frames[0] continues after the last queued frame, or at t0 if given
    // (the queue is then cut where the new frames begin).
    const start = t0 ?? this.refT0 + (this.ref.length / this.refSize) * period;
    const keep = Math.max(0, Math.min(this.ref.length / this.refSize, Math.ceil((start - this.refT0) / period - 1e-9)));
    const next = new Float64Array((keep * this.refSize) + frames.length);
    next.set(this.ref.subarray(0, keep * this.refSize));
    next.set(frames, keep * this.refSize);
    this.ref = next;
    if (keep === 0) this.refT0 = start;
  }

  /** Reference frames still ahead of sim time. */
  queuedFrames(): number {
    const n = this.ref.length / this.refSize;
    const ahead = n - Math.floor((this.simTime - this.refT0) * this.skeleton.fps + 1e-9) - 1;
    return Math.max(0, Math.min(n, ahead));
  }

  /** The planned actor ŷ (frames × nJoints × 3 Y-up, 30 fps from sim time t0) for the policy; replaces the last. */
  setActorPlan(joints: Float64Array, t0: number): void {
    if (joints.length % (3 * this.skeleton.nJoints) !== 0) throw new Error(`actor plan must be a multiple of ${3 * this.skeleton.nJoints} floats`);
    this.actorPlan = joints.slice();
    this.actorPlanT0 = t0;
  }

  /** The actor's body poses, nBodies × 7 Y-up; applied to the mocap bodies from the next step on. */
  setActor(poses: ArrayLike<number>): void {
    this.actor.set(poses);
    this.actorSet = true;
    this.applyActor();
  }

  /** Simulates one control step (substeps MuJoCo steps) with the PD tracker and the root assist. */
  step(): StepResult {
    const reset = this.beginStep();
    return this.finishStep(null, reset);
  }

  /**
   * First half of a control step: fault check, the reference target at its end and,
   * with a policy attached, the policy's inputs (read them with policyInputs()).
   * Returns the fault reset reason, if there was one.
   */
  beginStep(): string | undefined {
    this.stepStart = performance.now();
    let reset: string | undefined;
    const d = this.data, q = this.rootQpos;
    const bad = this.fault() || this.fallen();
    if (bad) reset = this.faultReset(bad);
    else {
      this.lastGround[0] = d.qpos[q];
      this.lastGround[1] = d.qpos[q + 1];
      this.lastGround[2] = this.heading();
    }
    this.updateTarget();
    if (this.policy) this.updatePolicyInputs();
    return reset;
  }

  /**
   * Second half: PD targets and the substeps. `actions` (one per MuJoCo actuator, from
   * the policy) are residuals on the reference's targets, and then the root assist is off:
   * the policy was trained to stand without it. null: plain PD tracking with the assist.
   */
  finishStep(actions: ArrayLike<number> | null, reset?: string): StepResult {
    const d = this.data;
    if (actions && this.policy) {
      this.policyControls(actions, d.ctrl);
    } else {
      // Position actuators with joint damping pull toward q_ref but brake on q̇, so a moving
      // reference is followed kd/kp late (0.1 s here): a swing foot landed 0.3 m short of its
      // step and the body walked off its feet. Leading the target by kd/kp · q̇_ref makes the
      // torque kp (q_ref − q) + kd (q̇_ref − q̇), a PD on the reference's velocity too. The upper
      // body's targets also carry its gravity (and Coriolis) torque, qfrc_bias / kp, so an arm held
      // out does not sag below its reference. (The legs stand on the floor: their bias is not theirs to carry.)
      // The offset is capped: a jump in the reference (an IK twist flip) is not a velocity to follow.
      const T = this.target, B = this.targetBefore, ff = this.hasReference ? 1 / this.controlDt : 0, bias = d.qfrc_bias;
      for (let k = 0; k < this.nH; k++) {
        const lead = this.pdLead[k] * ff * (T[7 + k] - B[7 + k]) + this.pdGravity[k] * bias[this.hingeDof[k]];
        d.ctrl[this.hingeAct[k]] = T[7 + k] + Math.max(-MAX_PD_OFFSET, Math.min(MAX_PD_OFFSET, lead));
      }
    }
    const assist = !(actions && this.policy);
    this.policyActive = !assist;
    if (assist) this.policyMs = 0;
    let force = 0, torque = 0;
    for (let i = 0; i < this.substeps; i++) {
      [force, torque] = assist ? this.applyAssist() : this.clearAssist();
      const before = d.time;
      this.mj.mj_step(this.model, d);
      // MuJoCo resets the data itself (and rewinds d.time) when it meets a bad state.
      const why = d.time < before ? 'mujoco-reset' : this.fault();
      if (why) {
        reset = this.faultReset(why);
        break;
      }
    }
    this.assistForce = force;
    this.assistTorque = torque;
    this.simTime += this.controlDt;
    this.controlStep++;
    this.countContacts();
    this.lastMs = performance.now() - this.stepStart;
    return { ms: this.lastMs, reset };
  }

  /* ------------------------------------------------------------ policy */

  /**
   * The policy's PD targets into out (one per actuator): its actions as residuals on the reference's
   * next angles q, led by kd/kp × the reference's velocity out of q (capped at the sidecar's lead_max),
   * as training/humanx/policy/spec.py's pd_base. A non-finite action leaves the base.
   */
  policyControls(actions: ArrayLike<number>, out: { [a: number]: number }): void {
    const sp = this.policy!.spec, T = this.target, A = this.targetAfter, cap = sp.leadMax;
    const perS = cap > 0 && this.hasReference ? 1 / this.controlDt : 0;
    for (let a = 0; a < this.model.nu; a++) {
      const h = 7 + this.actHinge[a], lead = this.pdLead[this.actHinge[a]] * perS * (A[h] - T[h]);
      const base = T[h] + Math.max(-cap, Math.min(cap, lead));
      const u = base + sp.actionScale * actions[a];
      out[a] = Math.min(sp.ctrlHigh[a], Math.max(sp.ctrlLow[a], Number.isFinite(u) ? u : base));
    }
  }

  /** Lets a tracking policy drive finishStep; its inputs are kept from the next beginStep on. */
  attachPolicy(spec: PolicySpec): void {
    this.detachPolicy();
    if (spec.nJoints !== this.skeleton.nJoints || spec.ctrlLow.length !== this.model.nu)
      throw new Error('policy spec does not fit this model');
    const fk = new this.mj.MjData(this.model);
    this.policy = { spec, inputs: createPolicyInputs(spec), fk, frame: new Float64Array(this.refSize), primed: false, shift: new Float64Array(2) };
  }

  detachPolicy(): void {
    this.policy?.fk.delete();
    this.policy = null;
  }

  /** The attached policy's inputs for the step begun by beginStep (null without a policy). */
  policyInputs(): PolicyInputs | null {
    return this.policy ? this.policy.inputs : null;
  }

  /**
   * Own state from MuJoCo (as obs.py's env gathers it), reference joints at t+k (k in refOffsets) through the
   * scratch data's kinematics (as reference.py computes them), and the actor's history.
   */
  private updatePolicyInputs(): void {
    this.leashIdleAnchor();
    const P = this.policy!, x = P.inputs, sp = P.spec, d = this.data, J = sp.nJoints;
    const xpos = d.xpos, xmat = d.xmat, cvel = d.cvel, com = d.subtree_com, pc = 3 * this.pelvis;
    for (let j = 0; j < J; j++) {
      const b = this.reactorBody[j];
      for (let i = 0; i < 3; i++) x.pos[3 * j + i] = xpos[3 * b + i];
      for (let i = 0; i < 9; i++) x.rot[9 * j + i] = xmat[9 * b + i];
      // cvel is (angular, linear) at the tree's centre of mass: move the linear part to the body origin
      const wx = cvel[6 * b], wy = cvel[6 * b + 1], wz = cvel[6 * b + 2];
      const rx = xpos[3 * b] - com[pc], ry = xpos[3 * b + 1] - com[pc + 1], rz = xpos[3 * b + 2] - com[pc + 2];
      x.angvel[3 * j] = wx;
      x.angvel[3 * j + 1] = wy;
      x.angvel[3 * j + 2] = wz;
      x.vel[3 * j] = cvel[6 * b + 3] + (wy * rz - wz * ry);
      x.vel[3 * j + 1] = cvel[6 * b + 4] + (wz * rx - wx * rz);
      x.vel[3 * j + 2] = cvel[6 * b + 5] + (wx * ry - wy * rx);
    }
    const fk = P.fk, f = P.frame, sh = P.shift, body = this.anchorOf(d.xpos, sp);
    if (sp.refLeash > 0 && this.sampleReference(this.simTime, f, true)) {
      this.writePoseQpos(f, 0, fk.qpos);
      this.mj.mj_kinematics(this.model, fk);
      const ref = this.anchorOf(fk.xpos, sp);
      this.leashReference(sh, sp, body[0] - ref[0], body[1] - ref[1]);
    } else sh.fill(0);
    sp.refOffsets.forEach((k, n) => {
      const idle = !this.sampleReference(this.simTime + k * this.controlDt, f, true);
      // idle: standing in the default pose at the anchor
      if (idle) this.writeStandingQpos(fk.qpos, this.idleAnchor[0], this.idleAnchor[1], this.idleAnchor[2]);
      else this.writePoseQpos(f, 0, fk.qpos);
      this.mj.mj_kinematics(this.model, fk);
      const fx = fk.xpos, o = n * J * 3;
      // a move over the floor commutes with the kinematics: the frame's own share of the shift is added after it
      let mx = 0, my = 0;
      if (!idle) {
        const ref = this.anchorOf(fx, sp), share = notPast(sh[0], sh[1], body[0] - ref[0], body[1] - ref[1]);
        [mx, my] = [share * sh[0], share * sh[1]];
      }
      for (let j = 0; j < J; j++) {
        const b = 3 * this.reactorBody[j], r = o + 3 * j;
        x.refFuture[r] = fx[b] + mx;
        x.refFuture[r + 1] = fx[b + 1] + my;
        x.refFuture[r + 2] = fx[b + 2];
      }
    });
    // y_real and ŷ: the captured and the planned actor's key joints now, appended to their
    // windows (the first step fills them). Where no plan covers the present, ŷ = y_real (w = 0).
    const key = sp.keyJoints, nk = key.length, T = sp.actorWindow, row = 3 * nk, last = (T - 1) * row;
    const real = x.actorReal, plan = x.actorPlan;
    real.copyWithin(0, row);
    plan.copyWithin(0, row);
    for (let i = 0; i < nk; i++) toMujoco(this.actor, POSE * key[i], real, last + 3 * i);
    const J3 = 3 * this.skeleton.nJoints, n = this.actorPlan.length / J3;
    const u = (this.simTime - this.actorPlanT0) * this.skeleton.fps;
    if (n > 1 && u >= 0 && u <= n - 1) {
      const i0 = Math.min(n - 2, Math.floor(u)), w = u - i0, A = this.actorPlan, p = [0, 0, 0];
      for (let i = 0; i < nk; i++) {
        const a = i0 * J3 + 3 * key[i];
        for (let c = 0; c < 3; c++) p[c] = (1 - w) * A[a + c] + w * A[a + J3 + c];
        toMujoco(p, 0, plan, last + 3 * i);
      }
    } else plan.set(real.subarray(last, last + row), last);
    if (!P.primed)
      for (let t = 0; t < T - 1; t++) {
        real.copyWithin(t * row, last, last + row);
        plan.copyWithin(t * row, last, last + row);
      }
    P.primed = true;
  }
  /** Resets the reactor standing where it is (home: where it stood at the start); reason is reported as given. */
  reset(reason = 'request', home = false): string {
    const d = this.data, q = this.rootQpos;
    if (home) this.lastGround.splice(0, 3, ...this.home);
    else if (Number.isFinite(d.qpos[q]) && Number.isFinite(d.qpos[q + 1])) {
      this.lastGround[0] = d.qpos[q];
      this.lastGround[1] = d.qpos[q + 1];
      const h = this.heading();
      if (Number.isFinite(h)) this.lastGround[2] = h;
    }
    return this.faultReset(reason);
  }

  /** Test hook: poisons the reactor's velocities. */
  injectNaN(): void {
    this.data.qvel[this.rootDof + 6] = NaN;
  }

  /* ------------------------------------------------------------ state IO */

  /** Writes the published state (see src/core/protocol.ts) into a payload. */
  writeState(out: Float64Array, L: StateLayout, paused: boolean): void {
    const d = this.data, sc = L.scalars;
    out[sc + SCALAR.SIM_TIME] = this.simTime;
    out[sc + SCALAR.PHYSICS_MS] = this.lastMs;
    out[sc + SCALAR.ASSIST_FORCE] = this.assistForce;
    out[sc + SCALAR.ASSIST_TORQUE] = this.assistTorque;
    out[sc + SCALAR.RESET_COUNT] = this.resetCount;
    out[sc + SCALAR.CONTACTS_REACTOR_ACTOR] = this.contactsReactorActor;
    out[sc + SCALAR.CONTACTS_REACTOR_FLOOR] = this.contactsReactorFloor;
    out[sc + SCALAR.CONTROL_STEP] = this.controlStep;
    out[sc + SCALAR.QUEUED_FRAMES] = this.queuedFrames();
    out[sc + SCALAR.PAUSED] = paused ? 1 : 0;
    out[sc + SCALAR.TRACKER] = this.policyActive ? 1 : 0;
    out[sc + SCALAR.POLICY_MS] = this.policyMs;
    const xpos = d.xpos, xquat = d.xquat;
    for (let i = 0; i < L.nBodies; i++) {
      const r = this.reactorBody[i], a = this.actorBody[i];
      fromMujoco(xpos, 3 * r, out, L.reactorBodies + POSE * i);
      quatFromMujoco(xquat, 4 * r, out, L.reactorBodies + POSE * i + 3);
      fromMujoco(xpos, 3 * a, out, L.actorBodies + POSE * i);
      quatFromMujoco(xquat, 4 * a, out, L.actorBodies + POSE * i + 3);
    }
    // A joint sits at the origin of its own body (bodies 0..nJoints-1 are the joints).
    for (let j = 0; j < L.nJoints; j++) {
      fromMujoco(xpos, 3 * this.reactorBody[j], out, L.reactorJoints + 3 * j);
      fromMujoco(xpos, 3 * this.actorBody[j], out, L.actorJoints + 3 * j);
    }
    this.writeReactorState(out, L.reactorState);
  }

  /** Reactor state (see reactorStateSize) at out[o..]. */
  writeReactorState(out: Float64Array, o: number): void {
    const d = this.data, q = this.rootQpos, v = this.rootDof, nH = this.nH;
    fromMujoco(d.qpos, q, out, o);
    quatFromMujoco(d.qpos, q + 3, out, o + 3);
    for (let k = 0; k < nH; k++) out[o + 7 + k] = d.qpos[this.hingeQpos[k]];
    fromMujoco(d.qvel, v, out, o + 7 + nH);
    fromMujoco(d.qvel, v + 3, out, o + 10 + nH);
    for (let k = 0; k < nH; k++) out[o + 13 + nH + k] = d.qvel[this.hingeDof[k]];
  }

  /**
   * Resumes from a published payload (after a worker restart): reactor state,
   * sim time and counters. A non-finite payload resumes standing at its ground position.
   */
  resume(raw: Float64Array, L: StateLayout): void {
    const sc = L.scalars, o = L.reactorState, n = reactorStateSize(this.nH);
    this.simTime = raw[sc + SCALAR.SIM_TIME];
    this.controlStep = raw[sc + SCALAR.CONTROL_STEP];
    this.resetCount = raw[sc + SCALAR.RESET_COUNT];
    const d = this.data, q = this.rootQpos, v = this.rootDof, nH = this.nH;
    this.writePoseQpos(raw, o, d.qpos);
    toMujoco(raw, o + 7 + nH, d.qvel, v);
    toMujoco(raw, o + 10 + nH, d.qvel, v + 3);
    for (let k = 0; k < nH; k++) d.qvel[this.hingeDof[k]] = raw[o + 13 + nH + k];
    const finite = raw.subarray(o, o + n).every(Number.isFinite);
    if (!finite) return void this.faultReset('resume-nan');
    this.mj.mj_forward(this.model, d);
    this.lastGround[0] = d.qpos[q];
    this.lastGround[1] = d.qpos[q + 1];
    this.lastGround[2] = this.heading();
  }

  /** The compiled model's actuators in MuJoCo order: names, position gains kp, ctrl ranges (what policy.json must match). */
  actuators(): Actuators {
    const nu = this.model.nu, gain = this.model.actuator_gainprm as Float64Array, range = this.model.actuator_ctrlrange as Float64Array;
    return {
      names: Array.from({ length: nu }, (_, a) => this.mj.mj_id2name(this.model, this.mj.mjtObj.mjOBJ_ACTUATOR.value, a)),
      kp: Array.from({ length: nu }, (_, a) => gain[a * 10]), // mjNGAIN = 10 per actuator, kp first
      ctrlRange: Array.from({ length: nu }, (_, a) => [range[2 * a], range[2 * a + 1]]),
    };
  }

  /** MuJoCo qpos address of each skeleton hinge (skeleton dof order). */
  hingeQposAddresses(): Int32Array {
    return this.hingeQpos.slice();
  }

  /** Test hook: the whole model's qpos and qvel in MuJoCo order (e.g. a Python env state), then mj_forward. */
  loadMujocoState(qpos: ArrayLike<number>, qvel: ArrayLike<number>): void {
    const d = this.data;
    for (let i = 0; i < this.model.nq; i++) d.qpos[i] = qpos[i];
    for (let i = 0; i < this.model.nv; i++) d.qvel[i] = qvel[i];
    this.mj.mj_forward(this.model, d);
  }

  /**
   * The actor's mocap geoms collide with nothing from now on, as in training's evaluation
   * (training/humanx/policy/env.py disable_actor_collisions); for benchmarks. Returns how many geoms that is.
   */
  disableActorCollisions(): number {
    const m = this.model, mocap = m.body_mocapid as Int32Array, body = m.geom_bodyid as Int32Array;
    const contype = m.geom_contype as Int32Array, conaffinity = m.geom_conaffinity as Int32Array;
    let n = 0;
    for (let g = 0; g < m.ngeom; g++)
      if (mocap[body[g]] >= 0) {
        contype[g] = 0;
        conaffinity[g] = 0;
        n++;
      }
    return n;
  }

  /** Y-up position of a reactor body (skeleton body index), for tests and benchmarks. */
  reactorBodyPosition(i: number): Vec3 {
    const out: Vec3 = [0, 0, 0];
    fromMujoco(this.data.xpos, 3 * this.reactorBody[i], out, 0);
    return out;
  }

  /* ------------------------------------------------------------ internals */

  private applyActor(): void {
    const d = this.data;
    for (let i = 0; i < this.actorMocap.length; i++) {
      const mid = this.actorMocap[i];
      toMujoco(this.actor, POSE * i, d.mocap_pos, 3 * mid);
      quatToMujoco(this.actor, POSE * i + 3, d.mocap_quat, 4 * mid);
    }
  }

  /**
   * spec.ref_leash (training/humanx/policy/env.py's _leash): the observed reference's shift shrinks by
   * refLeashReturn per second and to no further than the body (notPast), then is dragged until the body's leash
   * anchor is within refLeash of the reference's moved by it; (ex, ey) = body anchor minus reference anchor. A body a
   * few cm beside a still plan then stands where it is instead of stepping back at once.
   */
  private leashReference(sh: Float64Array, sp: PolicySpec, ex: number, ey: number): void {
    const n = Math.hypot(sh[0], sh[1]), keep = n > 0 ? Math.max(0, 1 - (sp.refLeashReturn * this.controlDt) / n) : 0;
    sh[0] *= keep;
    sh[1] *= keep;
    const k = notPast(sh[0], sh[1], ex, ey);
    sh[0] *= k;
    sh[1] *= k;
    pullWithin(sh, ex - sh[0], ey - sh[1], sp.refLeash);
  }

  /** The ground point (MuJoCo x, y) the leash measures in a pose: the mean of spec.refLeashAnchor's joints in xpos. */
  private anchorOf(xpos: Float64Array, sp: PolicySpec): [number, number] {
    let ax = 0, ay = 0;
    for (const j of sp.refLeashAnchor) {
      ax += xpos[3 * this.reactorBody[j]];
      ay += xpos[3 * this.reactorBody[j] + 1];
    }
    return [ax / sp.refLeashAnchor.length, ay / sp.refLeashAnchor.length];
  }

  /** A pose at src[at] (Y-up root position, quaternion, hinges: a reference frame) as the sim body's qpos. */
  private writePoseQpos(src: ArrayLike<number>, at: number, qpos: Float64Array): void {
    const q = this.rootQpos;
    toMujoco(src, at, qpos, q);
    quatToMujoco(src, at + 3, qpos, q + 3);
    for (let i = 0; i < this.nH; i++) qpos[this.hingeQpos[i]] = src[at + 7 + i];
  }

  /** Keeps the idle anchor within IDLE_LEASH of the pelvis (ground plane). */
  private leashIdleAnchor(): void {
    const d = this.data, q = this.rootQpos, a = this.idleAnchor;
    pullWithin(a, d.qpos[q] - a[0], d.qpos[q + 1] - a[1], IDLE_LEASH);
  }

  private setIdleAnchor(x: number, y: number, heading: number): void {
    this.idleAnchor[0] = x;
    this.idleAnchor[1] = y;
    this.idleAnchor[2] = heading;
  }

  /** Pelvis heading: angle of its forward axis about up, in the MuJoCo ground plane. */
  private heading(): number {
    const xq = this.data.qpos, q = this.rootQpos + 3;
    const f = rotate(xq[q], xq[q + 1], xq[q + 2], xq[q + 3], this.forward);
    return Math.atan2(f[1], f[0]);
  }

  /** Pelvis height for standing in the default pose with the feet as low as in the rest pose. */
  private defaultStandHeight(): number {
    const s = this.skeleton;
    const pos = new Float64Array(3 * s.nJoints);
    forwardKinematics(s, [s.rest[0], s.rest[1], s.rest[2]], [1, 0, 0, 0], s.defaultPose, pos);
    let drop = Infinity;
    for (const name of s.keyJoints.feet ?? []) {
      const j = s.jointNames.indexOf(name);
      drop = Math.min(drop, pos[3 * j + 1] - s.rest[3 * j + 1]);
    }
    return s.rest[1] - (Number.isFinite(drop) ? drop : 0);
  }

  /** Writes the reactor standing in the default pose at ground (x, y, heading) into a qpos. */
  private writeStandingQpos(qpos: Float64Array, x: number, y: number, heading: number): void {
    const q = this.rootQpos;
    qpos[q] = x;
    qpos[q + 1] = y;
    qpos[q + 2] = this.standHeight;
    // heading-only rotation about MuJoCo's up (z)
    qpos[q + 3] = Math.cos(heading / 2);
    qpos[q + 4] = 0;
    qpos[q + 5] = 0;
    qpos[q + 6] = Math.sin(heading / 2);
    for (let k = 0; k < this.nH; k++) qpos[this.hingeQpos[k]] = this.skeleton.defaultPose[k];
  }

  /** Puts the reactor standing in the default pose at ground (x, y, heading), at rest. */
  private standAt(g: Vec3): void {
    const d = this.data;
    this.writeStandingQpos(d.qpos, g[0], g[1], g[2]);
    for (let k = 0; k < this.nH; k++) d.ctrl[this.hingeAct[k]] = this.skeleton.defaultPose[k];
    for (let i = 0; i < this.model.nv; i++) d.qvel[i] = 0;
    for (let i = 0; i < d.qacc_warmstart.length; i++) d.qacc_warmstart[i] = 0;
    for (let i = 0; i < d.xfrc_applied.length; i++) d.xfrc_applied[i] = 0;
    if (this.actorSet) this.applyActor();
    this.mj.mj_forward(this.model, d);
  }

  private faultReset(reason: string): string {
    const g = this.lastGround;
    const far = Math.hypot(g[0], g[1]) > this.floorHalfSize;
    // Off the floor there is no "where it was": stand again at the world origin.
    this.standAt(far ? [0, 0, g[2]] : g);
    this.ref = new Float64Array(0);
    this.fallenFor = 0;
    if (far) this.setIdleAnchor(0, 0, g[2]);
    else this.setIdleAnchor(g[0], g[1], g[2]);
    this.resetCount++;
    return reason;
  }

  /**
   * 'fell' when the head has been below the policy's fall line for FALLEN_RESET_S (the
   * policy was never trained to get up). PD + assist holds the pelvis up and is not checked.
   */
  private fallen(): string {
    if (!this.policy || !this.policyActive) return (this.fallenFor = 0), '';
    const down = this.data.xpos[3 * this.headBody + 2] < this.policy.spec.fallHeight;
    this.fallenFor = down ? this.fallenFor + this.controlDt : 0;
    return this.fallenFor >= FALLEN_RESET_S ? 'fell' : '';
  }

  /** Why the reactor's state is unusable, or '' if it is fine. */
  private fault(): string {
    const d = this.data, q = this.rootQpos, m = this.model;
    const qpos = d.qpos, qvel = d.qvel, qacc = d.qacc;
    for (let i = 0; i < m.nq; i++) if (!Number.isFinite(qpos[i])) return 'nan';
    for (let i = 0; i < m.nv; i++) {
      if (!Number.isFinite(qvel[i]) || !Number.isFinite(qacc[i])) return 'nan';
      if (Math.abs(qvel[i]) > MAX_QVEL) return 'qvel';
      if (Math.abs(qacc[i]) > MAX_QACC) return 'qacc';
    }
    if (qpos[q + 2] < 0) return 'below-floor';
    if (Math.hypot(qpos[q], qpos[q + 1]) > this.floorHalfSize) return 'far-away';
    return '';
  }

  /**
   * The queued reference at sim time t, interpolated (root nlerp), into out; false when
   * t is outside the queue. clamp: past the last frame, hold the last frame instead.
   */
  private sampleReference(t: number, out: Float64Array, clamp = false): boolean {
    const n = this.ref.length / this.refSize, sz = this.refSize;
    let u = (t - this.refT0) * this.skeleton.fps;
    if (n === 0 || u < -1e-9) return false;
    if (u > n - 1 + 1e-9) {
      if (!clamp) return false;
      u = n - 1;
    }
    const i = Math.min(n - 2, Math.floor(u + 1e-9));
    if (i < 0) {
      out.set(this.ref.subarray(0, sz));
      return true;
    }
    const w = Math.min(1, Math.max(0, u - i)), a = i * sz, b = a + sz, r = this.ref;
    for (let k = 0; k < sz; k++) out[k] = (1 - w) * r[a + k] + w * r[b + k];
    // nlerp on the shorter arc
    const dot = r[a + 3] * r[b + 3] + r[a + 4] * r[b + 4] + r[a + 5] * r[b + 5] + r[a + 6] * r[b + 6];
    if (dot < 0) for (let k = 3; k < 7; k++) out[k] = (1 - w) * r[a + k] - w * r[b + k];
    const nq = Math.hypot(out[3], out[4], out[5], out[6]) || 1;
    for (let k = 3; k < 7; k++) out[k] /= nq;
    return true;
  }

  /** Reference at the end of this control step (interpolated), or the standing idle reference. */
  private updateTarget(): void {
    const fps = this.skeleton.fps, n = this.ref.length / this.refSize, T = this.target, sz = this.refSize;
    const t = this.simTime + this.controlDt, u = (t - this.refT0) * fps;
    this.hasReference = this.sampleReference(t, T);
    if (this.hasReference) this.sampleReference(t + this.controlDt, this.targetAfter, true);
    const B = this.targetBefore, v = this.refVel;
    if (this.hasReference && this.sampleReference(this.simTime, B, true)) {
      const dp = [0, 1, 2].map((i) => (T[i] - B[i]) / this.controlDt);
      toMujoco(dp, 0, v, 0);
    } else v.fill(0);
    if (this.hasReference) {
      // Drop frames that are behind us for good.
      const behind = Math.max(0, Math.floor(u) - 1);
      if (behind > 0) {
        this.ref = this.ref.slice(behind * sz);
        this.refT0 += behind / fps;
      }
    } else {
      if (this.hadReference) {
        // the plan ran out: stand where it ended
        const d = this.data, q = this.rootQpos;
        this.setIdleAnchor(d.qpos[q], d.qpos[q + 1], this.heading());
      }
      if (n > 0 && u > n - 1) this.ref = new Float64Array(0);
      T.set(this.skeleton.defaultPose, 7);
    }
    this.hadReference = this.hasReference;
  }

  /** Zeroes the pelvis' applied wrench (the policy runs without the assist). */
  private clearAssist(): [number, number] {
    const xf = this.data.xfrc_applied, b = 6 * this.pelvis;
    for (let i = 0; i < 6; i++) xf[b + i] = 0;
    return [0, 0];
  }

  /** Sets xfrc_applied on the pelvis from the spring–damper; returns |force|, |torque| applied. */
  private applyAssist(): [number, number] {
    const d = this.data, m = this.settings, q = this.rootQpos, b = 6 * this.pelvis;
    const xf = d.xfrc_applied;
    const k = Math.min(1, Math.max(0, m.assist));
    if (k === 0) return this.clearAssist();
    const qp = d.qpos;
    // Position target (MuJoCo frame) and target heading.
    const tgt: Vec3 = [0, 0, 0];
    let yaw: number;
    if (this.hasReference) {
      toMujoco(this.target, 0, tgt, 0);
      const tq: number[] = [0, 0, 0, 0];
      quatToMujoco(this.target, 3, tq, 0);
      const f = rotate(tq[0], tq[1], tq[2], tq[3], this.forward);
      yaw = Math.atan2(f[1], f[0]);
    } else {
      // Idle: hold the height, leave the ground position and heading where they are (damping only).
      tgt[0] = qp[q];
      tgt[1] = qp[q + 1];
      tgt[2] = this.standHeight;
      yaw = this.heading();
    }
    // The dampers act on the whole body's motion (centre-of-mass velocity, angular momentum), not on
    // the pelvis's own: the pelvis is light next to the gains, and damping its velocity at every
    // substep made it chatter (yaw at ±4 rad/s standing still, the torque at its cap), which tipped
    // a walking body onto its toes. mj_subtreeVel fills the subtree fields for the pelvis's tree.
    this.mj.mj_subtreeVel(this.model, d);
    const p3 = 3 * this.pelvis, vc = d.subtree_linvel, L = d.subtree_angmom;
    const F: Vec3 = [0, 0, 0];
    // The damper pulls toward the reference's velocity, not toward standing still: against a walking
    // reference a plain −kd·v braked the body with several hundred newtons and it fell behind its plan.
    for (let i = 0; i < 3; i++) F[i] = k * (this.kpPos * (tgt[i] - qp[q + i]) + this.kdPos * (this.refVel[i] - vc[p3 + i]));
    const fs = capScale(F, m.assistMaxForce);
    // Orientation: from the pelvis quaternion to upright-with-heading, as a world rotation vector.
    const w = qp[q + 3], x = qp[q + 4], y = qp[q + 5], z = qp[q + 6];
    const tw = Math.cos(yaw / 2), tx = 0, ty = 0, tz = Math.sin(yaw / 2);
    // e = target * conj(current)
    let ew = tw * w + tx * x + ty * y + tz * z;
    let ex = -tw * x + tx * w - ty * z + tz * y;
    let ey = -tw * y + ty * w - tz * x + tx * z;
    let ez = -tw * z + tz * w - tx * y + ty * x;
    if (ew < 0) { ew = -ew; ex = -ex; ey = -ey; ez = -ez; }
    const sn = Math.hypot(ex, ey, ez);
    const angle = 2 * Math.atan2(sn, ew);
    const rv: Vec3 = sn > 1e-12 ? [(ex / sn) * angle, (ey / sn) * angle, (ez / sn) * angle] : [0, 0, 0];
    // Angular momentum decays at the rate kd / I on every axis, whatever the body's inertia about it.
    const T: Vec3 = [0, 0, 0];
    for (let i = 0; i < 3; i++) T[i] = k * (this.kpRot * rv[i] - this.rotDampRate * L[p3 + i]);
    const ts = capScale(T, m.assistMaxTorque);
    for (let i = 0; i < 3; i++) {
      xf[b + i] = F[i];
      xf[b + 3 + i] = T[i];
    }
    return [fs, ts];
  }

  /** The reactor's geoms touching the actor's now, as "reactor geom~actor geom" -> deepest penetration (m, < 0). */
  reactorActorContacts(): Record<string, number> {
    const owner = this.geomOwner, out: Record<string, number> = {};
    const name = (g: number) => this.mj.mj_id2name(this.model, this.mj.mjtObj.mjOBJ_GEOM.value, g);
    this.eachContact((g1, g2, dist) => {
      const [r, a] = owner[g1] === 2 ? [g1, g2] : [g2, g1];
      if (owner[r] !== 2 || owner[a] !== 3) return;
      const key = `${name(r)}~${name(a)}`;
      out[key] = Math.min(out[key] ?? 0, dist);
    });
    return out;
  }

  private countContacts(): void {
    const owner = this.geomOwner;
    let ra = 0, rf = 0;
    this.eachContact((g1, g2) => {
      const a = owner[g1], b = owner[g2];
      if ((a === 2 && b === 3) || (a === 3 && b === 2)) ra++;
      else if ((a === 2 && b === 1) || (a === 1 && b === 2)) rf++;
    });
    this.contactsReactorActor = ra;
    this.contactsReactorFloor = rf;
  }

  /** Calls fn with each of MuJoCo's current contacts (its two geoms and their distance); frees every handle it gets. */
  private eachContact(fn: (geom1: number, geom2: number, dist: number) => void): void {
    const d = this.data, n = d.ncon;
    if (n === 0) return;
    const con = d.contact;
    try {
      for (let i = 0; i < n; i++) {
        const c = con.get(i);
        if (!c) continue;
        const [g1, g2, dist] = [c.geom1, c.geom2, c.dist];
        c.delete();
        fn(g1, g2, dist);
      }
    } finally {
      con.delete();
    }
  }
}

/** Rotates v by unit quaternion (w, x, y, z). */
function rotate(w: number, x: number, y: number, z: number, v: ArrayLike<number>): Vec3 {
  // v + 2w(u×v) + 2u×(u×v)
  const cx = y * v[2] - z * v[1], cy = z * v[0] - x * v[2], cz = x * v[1] - y * v[0];
  return [
    v[0] + 2 * (w * cx + y * cz - z * cy),
    v[1] + 2 * (w * cy + z * cx - x * cz),
    v[2] + 2 * (w * cz + x * cy - y * cx),
  ];
}

/**
 * The share (0..1) of the leash's shift (sx, sy) that moves the reference no further along it than the body is
 * (ex, ey: body minus reference): when the plan itself comes to a displaced body, the shift goes instead of
 * carrying the reference past it. Twin of env.py not_past.
 */
function notPast(sx: number, sy: number, ex: number, ey: number): number {
  return Math.min(1, Math.max(0, (ex * sx + ey * sy) / Math.max(sx * sx + sy * sy, 1e-24)));
}

/**
 * A ground point p (x, y in p[0], p[1]) that lies (dx, dy) short of the pelvis, moved towards it just enough to be
 * within `radius` (the idle anchor, the leashed reference's shift).
 */
function pullWithin(p: { [i: number]: number }, dx: number, dy: number, radius: number): void {
  const r = Math.hypot(dx, dy);
  if (r > radius) {
    p[0] += dx * (1 - radius / r);
    p[1] += dy * (1 - radius / r);
  }
}

/** Scales v in place to at most `cap` in length; returns its final length. */
function capScale(v: Vec3, cap: number): number {
  const n = Math.hypot(v[0], v[1], v[2]);
  if (n > cap && n > 0) {
    const s = cap / n;
    v[0] *= s;
    v[1] *= s;
    v[2] *= s;
    return cap;
  }
  return n;
}

/** MuJoCo's compile error text from whatever the binding threw. */
function mujocoReason(e: unknown): string {
  const msg = e instanceof Error ? e.message : typeof e === 'string' ? e : String(e);
  return msg.replace(/^MuJoCo Error:\s*/, '').trim() || 'MuJoCo could not load the model';
}
