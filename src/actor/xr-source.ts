/**
 * The XR actor: the headset drives the head (and, through the gait, the legs:
 * the pelvis follows the head over the floor), controllers or tracked hands
 * drive the wrists by IK. Poses come from the current XRFrame, mapped into the
 * world by the XR rig (the user's origin placed where the actor starts).
 *
 * The body is updated on the page's actor clock, not per XR frame (see main.ts):
 * sample() reads the head inside each XR frame; between frames update() uses the
 * last one, or, on the emulated headset, the emulator's current pose (mapped by
 * the viewer-to-device relation of the last frame), so that a slow renderer does
 * not make the person the physics sees move in jumps.
 */

import * as THREE from 'three';
import type { ActorPose } from './pose';
import type { ActorSource } from './source';
import { type Side, SIDES } from './body';
import { newTargets, type Puppet } from './puppet';

const UP = new THREE.Vector3(0, 1, 0);
/** WebXR views and grips look down −Z; the body's rest frame faces +Z. */
const FLIP = new THREE.Quaternion().setFromAxisAngle(UP, Math.PI);
/** Hand rest frames point the fingers along ±X (left +X); a grip points along −Z. */
const GRIP_TO_HAND: Record<Side, THREE.Quaternion> = {
  left: new THREE.Quaternion().setFromAxisAngle(UP, Math.PI / 2),
  right: new THREE.Quaternion().setFromAxisAngle(UP, -Math.PI / 2),
};

export interface XRInputs {
  renderer: THREE.WebGLRenderer;
  rig: THREE.Object3D;
  /** the grip (or tracked-hand wrist) object of each side, in rig space; null when not tracked */
  hand(side: Side): THREE.Object3D | null;
  /** the emulated headset's pose as last set (its own space), readable between XR frames; absent on a real headset */
  emulatedHead?(): { pos: THREE.Vector3; rot: THREE.Quaternion } | null;
}

const ONE = new THREE.Vector3(1, 1, 1);

export class XRSource implements ActorSource {
  readonly kind = 'xr';
  private readonly targets = newTargets();
  private readonly headPos = new THREE.Vector3();
  private readonly headRot = new THREE.Quaternion();
  /** world head (eye) pose of the last frame, for the API */
  readonly eye = { pos: new THREE.Vector3(), rot: new THREE.Quaternion() };

  /**
   * @param body the puppet whose solver, gait and proportions are shared
   * @param eyeFromHead eye point relative to the head joint, head rest frame
   */
  constructor(private readonly xr: XRInputs, private readonly body: Puppet, private readonly eyeFromHead: THREE.Vector3) {}

  /** world from the emulator's own space, as of the last XR frame; null before one */
  private deviceToWorld: THREE.Matrix4 | null = null;
  /** a head pose was read in this session (before that, update() leaves the pose as it was) */
  private sampled = false;

  /** The session ended: the next one starts from its own first frame. */
  end(): void {
    this.deviceToWorld = null;
    this.sampled = false;
  }

  /**
   * Reads the head into world space: the viewer pose of the current XR frame, else (between
   * frames, emulated headset only) the emulator's pose; false when neither is there.
   */
  sample(): boolean {
    const frame = this.xr.renderer.xr.getFrame();
    const space = this.xr.renderer.xr.getReferenceSpace();
    const vp = frame && space ? frame.getViewerPose(space) : null;
    const device = this.xr.emulatedHead?.() ?? null;
    const deviceM = device ? new THREE.Matrix4().compose(device.pos, device.rot, ONE) : null;
    let m: THREE.Matrix4;
    if (vp) {
      const { position: p, orientation: o } = vp.transform;
      this.xr.rig.updateMatrixWorld();
      m = new THREE.Matrix4().compose(new THREE.Vector3(p.x, p.y, p.z), new THREE.Quaternion(o.x, o.y, o.z, o.w), ONE);
      m.premultiply(this.xr.rig.matrixWorld);
      this.deviceToWorld = deviceM ? m.clone().multiply(deviceM.clone().invert()) : null;
    } else if (deviceM && this.deviceToWorld) m = this.deviceToWorld.clone().multiply(deviceM);
    else return false;
    m.decompose(this.eye.pos, this.eye.rot, new THREE.Vector3());
    this.sampled = true;
    return true;
  }

  update(dt: number, pose: ActorPose): void {
    const b = this.body, s = b.skel, t = this.targets;
    // outside an XR frame on a real headset sample() finds nothing: the eye the frame's sample() read stands
    if (!this.sample() && !this.sampled) return; // no head yet: the body stays as the puppet left it
    this.headRot.copy(this.eye.rot).multiply(FLIP);
    this.headPos.copy(this.eyeFromHead).applyQuaternion(this.headRot).negate().add(this.eye.pos);
    const fwd = new THREE.Vector3(0, 0, 1).applyQuaternion(this.headRot).setY(0);
    const heading = fwd.lengthSq() > 1e-6 ? Math.atan2(fwd.x, fwd.z) : b.heading;
    const headRest = b.solver.restFromPelvis('head');
    // The pelvis sits under the head (offset by the rest posture) and drops when the person crouches.
    const ground = new THREE.Vector3(-headRest.x, 0, -headRest.z).applyAxisAngle(UP, heading).add(this.headPos).setY(0);
    const drop = Math.max(0, s.rest[1] + headRest.y - this.headPos.y);
    b.ground.copy(ground);
    b.heading = heading;

    b.gait.update(dt, ground, heading, t.ankle, t.footYaw);
    t.pelvis.copy(ground).setY(Math.max(0.45 * s.rest[1], b.standHeight - b.gait.bob() - drop));
    t.heading = heading;
    t.bow = 0;
    const neckToHead = b.solver.restFromPelvis('head').sub(b.solver.restFromPelvis('neck'));
    t.neck = this.headPos.clone().sub(neckToHead.applyQuaternion(this.headRot));
    t.headRot = this.headRot;
    for (const side of SIDES) {
      const h = this.xr.hand(side);
      if (h) {
        h.updateMatrixWorld();
        const q = new THREE.Quaternion();
        h.matrixWorld.decompose(t.wrist[side], q, new THREE.Vector3());
        t.wristInWorld[side] = true;
        t.handRot[side] = q.multiply(GRIP_TO_HAND[side]);
      } else {
        const mirror = side === 'left' ? 1 : -1;
        t.wrist[side].set(0.1 * mirror, -0.95, 0.08).multiplyScalar(b.reach);
        t.wristInWorld[side] = false;
        t.handRot[side] = null;
      }
    }
    b.solver.solve(t, pose);
  }
}
