/**
 * WebXR: the ENTER VR button, sessions, controllers/hands, and the IWER headset
 * emulator (`?xr=emulate`) that stands in for a headset on desktop and in tests.
 * webxr-polyfill fills in where a browser has no navigator.xr at all.
 */

import * as THREE from 'three';
import { VRButton } from 'three/addons/webxr/VRButton.js';
import type { Side } from '../actor/body';

export type Mode = 'desktop' | 'xr' | 'emulated-xr';

/** local-floor puts the user's floor at y = 0, which the rig assumes; IWER only grants features that were requested. */
const SESSION_INIT: XRSessionInit = { requiredFeatures: ['local-floor'], optionalFeatures: ['hand-tracking'] };

type Vec3 = [number, number, number];
type Quat = [number, number, number, number];

interface EmulatedPose {
  position: { x: number; y: number; z: number; set(x: number, y: number, z: number): unknown };
  quaternion: { x: number; y: number; z: number; w: number; set(x: number, y: number, z: number, w: number): unknown };
}
interface EmulatedDevice extends EmulatedPose {
  controllers: Partial<Record<Side, EmulatedPose>>;
  controlMode: 'manual' | 'programmatic';
}

export class XRSessions {
  mode: Mode = 'desktop';
  /** the emulated headset (IWER), when `?xr=emulate` */
  device: EmulatedDevice | null = null;
  private readonly grips: THREE.Object3D[] = [];
  private readonly hands: THREE.XRHandSpace[] = [];
  private readonly handedness: (Side | null)[] = [null, null];

  private constructor(private readonly renderer: THREE.WebGLRenderer, rig: THREE.Object3D, private readonly onChange: (m: Mode) => void) {
    const xr = renderer.xr;
    xr.setReferenceSpaceType('local-floor');
    for (let i = 0; i < 2; i++) {
      const grip = xr.getControllerGrip(i), hand = xr.getHand(i);
      grip.addEventListener('connected', (e) => (this.handedness[i] = sideOf((e as unknown as { data: XRInputSource }).data)));
      grip.addEventListener('disconnected', () => (this.handedness[i] = null));
      rig.add(grip, hand);
      this.grips.push(grip);
      this.hands.push(hand);
    }
    xr.addEventListener('sessionstart', () => this.setMode(this.device ? 'emulated-xr' : 'xr'));
    xr.addEventListener('sessionend', () => this.setMode('desktop'));
  }

  /** Installs the emulator or polyfill as asked, then the ENTER VR button (which needs navigator.xr to exist first). */
  static async create(renderer: THREE.WebGLRenderer, rig: THREE.Object3D, opts: { emulate: boolean; devui: boolean },
    onChange: (m: Mode) => void): Promise<XRSessions> {
    const s = new XRSessions(renderer, rig, onChange);
    if (opts.emulate) {
      const { XRDevice, metaQuest3 } = await import('iwer');
      const device = new XRDevice(metaQuest3);
      // Chromium ships a native navigator.xr (with no headset behind it): replace it.
      device.installRuntime({ forceInstall: true });
      if (opts.devui) {
        const { DevUI } = await import('@iwer/devui');
        device.installDevUI(DevUI);
      }
      s.device = device as unknown as EmulatedDevice;
    } else if (!('xr' in navigator)) {
      const { default: WebXRPolyfill } = await import('webxr-polyfill');
      new WebXRPolyfill();
    }
    if ('xr' in navigator) document.body.appendChild(VRButton.createButton(renderer, SESSION_INIT));
    return s;
  }

  private setMode(m: Mode): void {
    this.mode = m;
    this.onChange(m);
  }

  /** The grip (controller) or tracked wrist of a side, in rig space; null when that side is not tracked. */
  hand(side: Side): THREE.Object3D | null {
    const i = this.handedness.indexOf(side);
    if (i < 0) return null;
    const wrist = this.hands[i].joints['wrist'];
    if (wrist?.visible) return wrist;
    return this.grips[i].visible ? this.grips[i] : null;
  }

  async enter(): Promise<void> {
    if (this.renderer.xr.isPresenting) return;
    if (!navigator.xr) throw new Error('WebXR is not available in this browser');
    const session = await navigator.xr.requestSession('immersive-vr', SESSION_INIT);
    await this.renderer.xr.setSession(session);
  }

  async exit(): Promise<void> {
    const session = this.renderer.xr.getSession();
    if (!session) return;
    const ended = new Promise<void>((resolve) => {
      const done = () => {
        this.renderer.xr.removeEventListener('sessionend', done);
        resolve();
      };
      this.renderer.xr.addEventListener('sessionend', done);
    });
    await session.end();
    await ended;
  }

  /** The emulated device, taken over from the DevUI's manual controls (which would overwrite poses set here). */
  private need(): EmulatedDevice {
    if (!this.device) throw new Error('no emulated headset: open the page with ?xr=emulate');
    this.device.controlMode = 'programmatic';
    return this.device;
  }

  /** The emulated headset's pose in its own space (null on a real one): readable between XR frames. */
  emulatedHead(): { pos: THREE.Vector3; rot: THREE.Quaternion } | null {
    const d = this.device;
    if (!d) return null;
    const { position: p, quaternion: q } = d;
    return { pos: new THREE.Vector3(p.x, p.y, p.z), rot: new THREE.Quaternion(q.x, q.y, q.z, q.w) };
  }

  /** Emulator: headset pose in the XR (local-floor) space; quat is w, x, y, z like every pose here. */
  setHeadPose(pos: Vec3, quat: Quat = [1, 0, 0, 0]): void {
    const d = this.need();
    d.position.set(...pos);
    d.quaternion.set(quat[1], quat[2], quat[3], quat[0]);
  }

  setControllerPose(side: Side, pos: Vec3, quat: Quat = [1, 0, 0, 0]): void {
    const c = this.need().controllers[side];
    if (!c) throw new Error(`the emulated headset has no ${side} controller`);
    c.position.set(...pos);
    c.quaternion.set(quat[1], quat[2], quat[3], quat[0]);
  }
}

const sideOf = (s: XRInputSource): Side | null => (s.handedness === 'left' || s.handedness === 'right' ? s.handedness : null);
