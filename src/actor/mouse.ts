/**
 * Mouse and keyboard puppeting: left-drag on the floor walks the actor there,
 * left-drag on one of its hands (or forearms) moves that hand by IK, number
 * keys play gestures. The camera orbits with the right button (see Stage), so
 * the left button is free for this.
 */

import * as THREE from 'three';
import type { Character } from '../scene/character';
import type { Puppet } from './puppet';
import type { Side } from './body';
import { gestureByKey } from './gestures';

/** a press whose ray passes this close to a hand or wrist body's origin grabs that hand (m) */
const GRAB_RADIUS_M = 0.08;

export interface PuppetInputHooks {
  /** called whenever the user drives the actor (so the page can switch to the puppet source) */
  onDrive(): void;
  onKey(key: string): void;
}

export function bindMouseKeyboard(
  canvas: HTMLCanvasElement, camera: THREE.Camera, floor: THREE.Object3D, actor: Character,
  puppet: Puppet, hooks: PuppetInputHooks,
): { marker: THREE.Object3D } {
  const ray = new THREE.Raycaster();
  const ndc = new THREE.Vector2();
  const marker = new THREE.Mesh(
    new THREE.RingGeometry(0.08, 0.12, 32).rotateX(-Math.PI / 2),
    new THREE.MeshBasicMaterial({ color: 0x3d7fd1, transparent: true, opacity: 0.8 }),
  );
  marker.position.y = 0.003;
  marker.visible = false;

  const handSide = (body: string): Side | null => {
    const m = /^(left|right)_(hand|wrist|elbow)$/.exec(body);
    return m ? (m[1] as Side) : null;
  };
  let drag: { kind: 'walk' } | { kind: 'hand'; side: Side; plane: THREE.Plane } | null = null;

  const cast = (e: PointerEvent) => {
    const r = canvas.getBoundingClientRect();
    ndc.set(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
    ray.setFromCamera(ndc, camera);
  };
  const walkTo = () => {
    const hit = ray.intersectObject(floor, false)[0];
    if (!hit) return;
    puppet.walkTo(hit.point.x, hit.point.z);
    marker.position.set(hit.point.x, 0.003, hit.point.z);
    marker.visible = true;
  };

  // A press on a hand or forearm grabs it; so does one that passes within GRAB_RADIUS_M of a hand, which is
  // a small target (and, on a slow machine, drawn where it was a frame ago).
  const grabbedHand = (): { side: Side; point: THREE.Vector3 } | null => {
    const hit = ray.intersectObject(actor.root, true)[0];
    const b = hit ? actor.bodyOf(hit.object) : -1;
    const side = b >= 0 ? handSide(actor.bodies[b].userData.body as string) : null;
    if (hit && side) return { side, point: hit.point };
    let best: { side: Side; point: THREE.Vector3 } | null = null, bestDist = GRAB_RADIUS_M;
    for (const body of actor.bodies) {
      const near = handSide(body.userData.body as string);
      if (!near || (body.userData.body as string).endsWith('elbow')) continue;
      const p = body.getWorldPosition(new THREE.Vector3());
      const d = ray.ray.distanceToPoint(p);
      if (d < bestDist) [best, bestDist] = [{ side: near, point: p }, d];
    }
    return best;
  };

  canvas.addEventListener('pointerdown', (e) => {
    if (e.button !== 0) return;
    cast(e);
    hooks.onDrive();
    const grab = grabbedHand();
    if (grab) {
      const normal = new THREE.Vector3();
      camera.getWorldDirection(normal);
      drag = { kind: 'hand', side: grab.side, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, grab.point) };
      puppet.setHand(grab.side, grab.point);
    } else {
      drag = { kind: 'walk' };
      walkTo();
    }
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    cast(e);
    if (drag.kind === 'walk') walkTo();
    else {
      const p = new THREE.Vector3();
      if (ray.ray.intersectPlane(drag.plane, p)) puppet.setHand(drag.side, p);
    }
  });
  const end = (e: PointerEvent) => {
    if (drag?.kind === 'hand') puppet.releaseHand(drag.side);
    drag = null;
    if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);

  window.addEventListener('keydown', (e) => {
    if (e.repeat || e.ctrlKey || e.metaKey || e.altKey) return;
    const g = gestureByKey(e.key);
    if (g) {
      hooks.onDrive();
      puppet.playGesture(g);
    } else if (e.key === 'Escape') {
      puppet.setHand('left', null);
      puppet.setHand('right', null);
    } else hooks.onKey(e.key);
  });
  return { marker };
}
