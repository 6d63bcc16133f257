/**
 * Procedural stepping that follows a moving pelvis: one foot swings at a time
 * (the stance foot stays planted, so nothing slides), the swing foot arcs to
 * where it will be needed half a step later, and the pelvis bobs over the
 * stance leg. Mouse walking and XR (head motion on the floor) both drive it.
 */

import * as THREE from 'three';
import { type Side, SIDES } from './body';

const SWING_S = 0.34;
const LIFT_M = 0.08;
const STEP_TRIGGER_M = 0.06;
const STEP_TRIGGER_RAD = 0.3;
/** beyond this the feet are teleported (e.g. a jump in the tracked head) */
const SNAP_M = 1.2;
/** m/s: from this ground speed on the gait counts as a full walk (arm swing, bob) */
const WALK_SPEED = 0.6;

interface Foot {
  planted: THREE.Vector3;
  yaw: number;
  swing: { from: THREE.Vector3; fromYaw: number; t: number } | null;
}

const wrapAngle = (a: number) => Math.atan2(Math.sin(a), Math.cos(a));

export class Gait {
  private readonly feet: Record<Side, Foot>;
  private last: Side = 'right';
  private readonly prev = new THREE.Vector3();
  private readonly vel = new THREE.Vector3();
  /** 0 standing … 1 walking, smoothed */
  walk = 0;
  /** advances with each step; arms swing with it */
  phase = 0;

  /**
   * @param hipHalfWidth lateral offset of each foot from the pelvis, m
   * @param ankleHeight ankle joint height when the foot is flat, m
   */
  constructor(private readonly hipHalfWidth: number, private readonly ankleHeight: number) {
    const foot = (): Foot => ({ planted: new THREE.Vector3(), yaw: 0, swing: null });
    this.feet = { left: foot(), right: foot() };
  }

  private home(side: Side, pelvis: THREE.Vector3, heading: number, lead: THREE.Vector3, out: THREE.Vector3) {
    const x = side === 'left' ? this.hipHalfWidth : -this.hipHalfWidth;
    return out.set(x, 0, 0).applyAxisAngle(new THREE.Vector3(0, 1, 0), heading).add(pelvis).add(lead).setY(this.ankleHeight);
  }

  /** Feet side by side under a standing pelvis facing `heading`. */
  reset(pelvis: THREE.Vector3, heading: number): void {
    const at = (side: Side) => this.home(side, pelvis, heading, new THREE.Vector3(), new THREE.Vector3());
    this.plant({ left: at('left'), right: at('right') }, { left: heading, right: heading }, pelvis, new THREE.Vector3());
  }

  /**
   * Starts from feet standing where they are (ankle ground positions; heights ignored) with these
   * yaws, under a pelvis at `pelvis` moving at `vel` (m/s over the ground): a plan continuing a history.
   */
  plant(ankle: Record<Side, THREE.Vector3>, yaw: Record<Side, number>, pelvis: THREE.Vector3, vel: THREE.Vector3): void {
    for (const side of SIDES) {
      const f = this.feet[side];
      f.planted.copy(ankle[side]).setY(this.ankleHeight);
      f.yaw = yaw[side];
      f.swing = null;
    }
    this.prev.copy(pelvis).setY(0);
    this.vel.copy(vel).setY(0);
    this.walk = Math.min(1, this.vel.length() / WALK_SPEED);
    // the foot further ahead stepped last: the one behind goes next
    const ahead = (side: Side) => this.vel.dot(this.feet[side].planted);
    this.last = ahead('left') > ahead('right') ? 'left' : 'right';
  }

  /** Steps the feet for a pelvis at `pelvis` (ground x, z used) facing `heading`; writes ankle targets and yaws. */
  update(dt: number, pelvis: THREE.Vector3, heading: number, ankle: Record<Side, THREE.Vector3>, yaw: Record<Side, number>): void {
    const ground = pelvis.clone().setY(0);
    if (dt > 0) this.vel.lerp(ground.clone().sub(this.prev).divideScalar(dt), Math.min(1, dt * 10));
    this.prev.copy(ground);
    const speed = this.vel.length();
    this.walk += (Math.min(1, speed / WALK_SPEED) - this.walk) * Math.min(1, dt * 6);
    const lead = this.vel.clone().multiplyScalar(SWING_S);
    const home = new THREE.Vector3();

    const error = (side: Side) => {
      const f = this.feet[side];
      this.home(side, ground, heading, lead, home);
      return { dist: home.distanceTo(f.planted), turn: Math.abs(wrapAngle(heading - f.yaw)) };
    };
    for (const side of SIDES) {
      const e = error(side);
      if (e.dist > SNAP_M) {
        this.reset(ground, heading);
        break;
      }
    }
    if (!SIDES.some((s) => this.feet[s].swing)) {
      // Alternate feet: the one that did not step last goes first if it needs to.
      const order: Side[] = this.last === 'left' ? ['right', 'left'] : ['left', 'right'];
      for (const side of order) {
        const e = error(side);
        if (e.dist > STEP_TRIGGER_M || e.turn > STEP_TRIGGER_RAD) {
          const f = this.feet[side];
          f.swing = { from: f.planted.clone(), fromYaw: f.yaw, t: 0 };
          this.last = side;
          break;
        }
      }
    }
    for (const side of SIDES) {
      const f = this.feet[side];
      if (f.swing) {
        f.swing.t = Math.min(1, f.swing.t + dt / SWING_S);
        const s = f.swing.t, k = s * s * (3 - 2 * s);
        this.home(side, ground, heading, lead, home);
        f.planted.lerpVectors(f.swing.from, home, k);
        f.yaw = f.swing.fromYaw + wrapAngle(heading - f.swing.fromYaw) * k;
        ankle[side].copy(f.planted);
        ankle[side].y += LIFT_M * Math.sin(Math.PI * s) * Math.min(1, f.swing.from.distanceTo(home) / 0.15);
        this.phase = (side === 'left' ? 0 : Math.PI) + Math.PI * s;
        if (s >= 1) {
          f.planted.copy(home);
          f.swing = null;
        }
      } else {
        ankle[side].copy(f.planted);
      }
      yaw[side] = f.yaw;
    }
  }

  /** a foot is in the air */
  get stepping(): boolean {
    return SIDES.some((s) => this.feet[s].swing !== null);
  }

  /** Pelvis height drop for the current step: low in double support, high over the stance leg. */
  bob(): number {
    const swing = SIDES.map((s) => this.feet[s].swing).find((x) => x);
    const lift = swing ? Math.sin(Math.PI * swing.t) : 0;
    return this.walk * (0.045 - 0.03 * lift);
  }
}
