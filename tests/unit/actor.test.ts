// The actor's kinematics: two-bone IK, the procedural gait (planted feet do not
// slide), walking to a target, gestures. Real skeleton.json, no DOM needed.
import { readFileSync } from 'node:fs';
import { describe, expect, test } from 'vitest';
import * as THREE from 'three';
import { parseSkeletonText } from '../../src/core/skeleton';
import { forwardKinematics } from '../../src/core/fk';
import { Puppet } from '../../src/actor/puppet';
import { XRSource } from '../../src/actor/xr-source';
import { twoBoneIK } from '../../src/actor/ik';
import { bodyPoses, jointPositions, restPose } from '../../src/actor/pose';

const skel = parseSkeletonText(readFileSync('public/models/skeleton.json', 'utf8'), 'public/models/skeleton.json');
const J = Object.fromEntries(skel.jointNames.map((n, i) => [n, i]));
const at = (p: Float64Array, j: number) => new THREE.Vector3(p[3 * j], p[3 * j + 1], p[3 * j + 2]);

describe('two-bone IK', () => {
  test('reaches reachable targets and bends towards the pole', () => {
    const u1 = new THREE.Vector3(0, -0.42, 0), u2 = new THREE.Vector3(0, -0.41, -0.01);
    const root = new THREE.Vector3(0.1, 0.9, 0.2);
    const q1 = new THREE.Quaternion(), q2 = new THREE.Quaternion();
    let seed = 1;
    const rnd = () => ((seed = (seed * 16807) % 2147483647) / 2147483647) * 2 - 1;
    for (let i = 0; i < 200; i++) {
      const dir = new THREE.Vector3(rnd(), rnd(), rnd()).normalize();
      const target = root.clone().addScaledVector(dir, 0.1 + 0.7 * Math.abs(rnd()));
      const pole = new THREE.Vector3(0, 0, 1);
      twoBoneIK(root, target, u1, u2, new THREE.Vector3(0, 0, 1), pole, q1, q2);
      const mid = root.clone().add(u1.clone().applyQuaternion(q1));
      const end = mid.clone().add(u2.clone().applyQuaternion(q2));
      expect(end.distanceTo(target)).toBeLessThan(1e-6);
      // the mid joint lies on the pole's side of the root-target line
      const line = target.clone().sub(root).normalize();
      const off = mid.clone().sub(root);
      off.addScaledVector(line, -off.dot(line));
      const poleOff = pole.clone().addScaledVector(line, -pole.dot(line));
      if (poleOff.length() > 0.1) expect(off.dot(poleOff)).toBeGreaterThanOrEqual(-1e-9);
    }
  });
});

describe('actor pose', () => {
  test('world-rotation FK agrees with src/core/fk.ts (hinge FK) for the same pose', () => {
    const p = new Puppet(skel, { x: 0.3, z: 1.5, heading: Math.PI });
    const pose = restPose(skel);
    p.update(1 / 30, pose);
    const mine = new Float64Array(skel.nJoints * 3);
    jointPositions(skel, pose, mine);
    // Convert to local XYZ Euler hinges (R = Rx Ry Rz, three's 'XYZ') and run the shared FK.
    const hinges = new Float64Array(skel.nHinges);
    for (let j = 1; j < skel.nJoints; j++) {
      const local = pose.rot[skel.parents[j]].clone().invert().multiply(pose.rot[j]);
      const e = new THREE.Euler().setFromQuaternion(local, 'XYZ');
      hinges.set([e.x, e.y, e.z], 3 * (j - 1));
    }
    const q = pose.rot[0];
    const theirs = new Float64Array(skel.nJoints * 3);
    forwardKinematics(skel, pose.root.toArray(), [q.w, q.x, q.y, q.z], hinges, theirs);
    for (let i = 0; i < mine.length; i++) expect(theirs[i]).toBeCloseTo(mine[i], 9);
    const bodies = new Float64Array(skel.nBodies * 7);
    bodyPoses(skel, pose, mine, bodies);
    const hand = skel.bodyNames.indexOf('left_hand');
    expect(Array.from(bodies.subarray(7 * hand, 7 * hand + 3))).toEqual(Array.from(mine.subarray(3 * J.left_wrist, 3 * J.left_wrist + 3)));
  });
});

describe('procedural gait', () => {
  const ankleH = skel.rest[3 * J.left_ankle + 1];

  test('walks to the target, faces the way it goes, alternates feet, and planted feet never slide', () => {
    const p = new Puppet(skel, { x: 0, z: 1.5, heading: Math.PI });
    const pose = restPose(skel);
    const dt = 1 / 60;
    p.update(dt, pose);
    p.walkTo(1.2, -1.0);
    let prev = new Float64Array(p.solver.positions);
    let steps = 0, slid = 0, maxHeadingErr = 0;
    const swinging = { left: false, right: false };
    for (let i = 0; i < 60 * 6; i++) {
      p.update(dt, pose);
      const cur = p.solver.positions;
      for (const side of ['left', 'right'] as const) {
        const a0 = at(prev, J[`${side}_ankle`]), a1 = at(cur, J[`${side}_ankle`]);
        const planted = (v: THREE.Vector3) => Math.abs(v.y - ankleH) < 1e-4;
        if (planted(a0) && planted(a1)) slid = Math.max(slid, Math.hypot(a1.x - a0.x, a1.z - a0.z));
        const up = a1.y > ankleH + 0.01;
        if (up && !swinging[side]) steps++;
        swinging[side] = up;
      }
      if (p.target && i > 60 && i < 150) {
        const fwd = new THREE.Vector3(0, 0, 1).applyQuaternion(pose.rot[0]);
        const travel = new THREE.Vector3(1.2, 0, -1.0).sub(at(cur, J.pelvis).setY(0)).normalize();
        maxHeadingErr = Math.max(maxHeadingErr, fwd.angleTo(travel));
      }
      prev = new Float64Array(cur);
    }
    const pelvis = at(p.solver.positions, J.pelvis);
    expect(Math.hypot(pelvis.x - 1.2, pelvis.z + 1.0)).toBeLessThan(0.06);
    expect(slid).toBeLessThan(1e-4);
    expect(steps).toBeGreaterThan(4);
    expect(maxHeadingErr).toBeLessThan(0.2);
    // standing again: both feet down, beside the pelvis
    for (const side of ['left', 'right'] as const) expect(at(p.solver.positions, J[`${side}_ankle`]).y).toBeCloseTo(ankleH, 4);
  });

  test('the pelvis bobs while walking and not while standing', () => {
    const p = new Puppet(skel, { x: 0, z: 0, heading: 0 });
    const pose = restPose(skel);
    const heights: number[] = [];
    for (let i = 0; i < 30; i++) p.update(1 / 60, pose);
    const still = at(p.solver.positions, J.pelvis).y;
    p.walkTo(0, 3);
    for (let i = 0; i < 120; i++) {
      p.update(1 / 60, pose);
      if (i > 40) heights.push(at(p.solver.positions, J.pelvis).y);
    }
    expect(Math.max(...heights) - Math.min(...heights)).toBeGreaterThan(0.01);
    expect(Math.max(...heights)).toBeLessThan(still + 1e-9);
  });
});

describe('gestures', () => {
  const run = (name: string, t: number) => {
    const p = new Puppet(skel, { x: 0, z: 0, heading: 0 });
    const pose = restPose(skel);
    p.update(1 / 60, pose);
    const rest = new Float64Array(p.solver.positions);
    p.playGesture(name);
    for (let i = 0; i < t * 60; i++) p.update(1 / 60, pose);
    return { rest, now: p.solver.positions };
  };
  test('wave lifts the right hand above the shoulder', () => {
    const { now } = run('wave', 1);
    expect(at(now, J.right_wrist).y).toBeGreaterThan(at(now, J.right_shoulder).y + 0.15);
  });
  test('offer holds the right hand out in front', () => {
    const { rest, now } = run('offer', 1.5);
    expect(at(now, J.right_wrist).z).toBeGreaterThan(at(rest, J.right_wrist).z + 0.3);
  });
  test('bow lowers the head and moves it forward', () => {
    const { rest, now } = run('bow', 1.3);
    expect(at(now, J.head).y).toBeLessThan(at(rest, J.head).y - 0.1);
    expect(at(now, J.head).z).toBeGreaterThan(at(rest, J.head).z + 0.2);
  });
  test('unknown gestures are refused by name', () => {
    const p = new Puppet(skel, { x: 0, z: 0, heading: 0 });
    expect(() => p.playGesture('juggle')).toThrow(/unknown gesture "juggle"/);
  });
});

describe('XR source on the actor clock', () => {
  // A fake renderer whose XR frame exists only while `inFrame` is set, as in three.js (the frame is
  // nulled after the animation callback): the actor clock calls update() between frames.
  const make = (emulated: THREE.Vector3 | null) => {
    const view = { pos: new THREE.Vector3(0, 1.6, 0) };
    let inFrame = false;
    const frame = { getViewerPose: () => ({ transform: { position: view.pos, orientation: { x: 0, y: 0, z: 0, w: 1 } } }) };
    const renderer = { xr: { getFrame: () => (inFrame ? frame : null), getReferenceSpace: () => ({}) } } as unknown as THREE.WebGLRenderer;
    const rig = new THREE.Object3D();
    rig.position.set(0, 0, 1.5);
    rig.rotation.y = Math.PI; // the user starts as the actor, facing the reactor
    const body = new Puppet(skel, { x: 0, z: 1.5, heading: Math.PI });
    const src = new XRSource({ renderer, rig, hand: () => null, emulatedHead: emulated ? () => ({ pos: emulated.clone(), rot: new THREE.Quaternion() }) : undefined },
      body, new THREE.Vector3(0, 0.08, 0.1));
    const pose = restPose(skel);
    const head = () => {
      const j = new Float64Array(3 * skel.nJoints);
      jointPositions(skel, pose, j);
      return at(j, J.head);
    };
    const frameAt = (x: number) => {
      view.pos.set(x, 1.6, 0);
      inFrame = true;
      src.sample();
      inFrame = false;
    };
    return { src, pose, head, frameAt };
  };

  test('before any XR frame the body is left alone; after one it follows the head read in that frame', () => {
    const { src, pose, head, frameAt } = make(null);
    const before = head();
    src.update(1 / 30, pose);
    expect(head().distanceTo(before)).toBe(0);
    frameAt(0.4); // one step to the user's right (rig turned: world −X)
    for (let i = 0; i < 30; i++) src.update(1 / 30, pose); // the clock ticks between frames
    expect(head().x).toBeCloseTo(before.x - 0.4, 1);
  });

  test('the emulated headset is followed between frames, mapped as the last frame mapped it', () => {
    const device = new THREE.Vector3(0, 1.6, 0);
    const { src, pose, head, frameAt } = make(device);
    frameAt(0); // calibrates device → world
    const start = head();
    device.set(0.4, 1.6, 0); // the test moves the emulator; no frame comes
    for (let i = 0; i < 30; i++) src.update(1 / 30, pose);
    expect(head().x).toBeCloseTo(start.x - 0.4, 1);
  });
});
