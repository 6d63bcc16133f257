import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { forwardKinematics } from '../../src/core/fk';
import { parseSkeletonText } from '../../src/core/skeleton';
import { FootSteps, STEP_WIDTH } from '../../src/planner/footsteps';
import { PoseIk } from '../../src/planner/ik';

const skel = parseSkeletonText(readFileSync('public/models/skeleton.json', 'utf8'), 'public/models/skeleton.json');
const J = skel.nJoints, J3 = 3 * J, fps = skel.fps;
const id = (n: string) => skel.jointNames.indexOf(n);
const LEGS = ['left', 'right'].flatMap((s) => ['knee', 'ankle', 'foot'].map((p) => id(`${s}_${p}`)));
const ANKLES = [id('left_ankle'), id('right_ankle')];

/**
 * One person in the default pose with the pelvis at (x, z), 3 cm below its rest height (a straight leg
 * cannot reach a foot moved sideways), facing +Z: its feet go where the pelvis goes (a glide).
 */
function standing(x: number, z: number, out: Float64Array, o: number): void {
  const pose = new Float64Array(J3);
  forwardKinematics(skel, [x, skel.rest[1] - 0.03, z], [1, 0, 0, 0], skel.defaultPose, pose);
  out.set(pose, o);
}
const frames = (n: number, z: (t: number) => number) => {
  const a = new Float64Array(n * J3);
  for (let t = 0; t < n; t++) standing(0, z(t), a, t * J3);
  return a;
};
const ankleHeight = (a: Float64Array, t: number, j: number) => a[t * J3 + 3 * j + 1];
const len = (a: Float64Array, o: number, i: number, k: number) => Math.hypot(a[o + 3 * i] - a[o + 3 * k], a[o + 3 * i + 1] - a[o + 3 * k + 1], a[o + 3 * i + 2] - a[o + 3 * k + 2]);

describe('FootSteps: the plan\'s legs step instead of gliding', () => {
  const H = 20, F = 40, speed = 0.7;
  const history = frames(H, () => 0);
  const stand = skel.rest[3 * ANKLES[0] + 1]; // a planted ankle's height: the rest pose's, feet flat
  /** each frame's ankle heights in the reference (FK of PoseIk's solution, bone by bone or with two-bone limbs) */
  const referenceAnkles = (p: Float64Array, twoBoneLimbs = false) => {
    const ik = new PoseIk(skel, { twoBoneLimbs }), ref = new Float64Array(7 + skel.nHinges), pos = new Float64Array(J3);
    return Array.from({ length: F }, (_, t) => {
      ik.solve(p, t * J3, ref, 0);
      forwardKinematics(skel, ref.subarray(0, 3), ref.subarray(3, 7), ref.subarray(7), pos);
      return ANKLES.map((j) => pos[3 * j + 1]);
    });
  };

  it('a pelvis gliding 0.9 m at 0.7 m/s: the feet lift, stand still while down, and keep up with the body', () => {
    const plan = frames(F, (t) => (speed * (t + 1)) / fps), glided = plan.slice(), steps = new FootSteps(skel);
    expect(steps.apply(plan, F, history, H, J3, 0)).toBe(true);
    // the plan (the planner's next history) keeps the planner's body height; the IK's copy bobs down with the steps
    const ref = plan.slice();
    steps.bobDown(ref, F, J3, 0);
    for (let t = 0; t < F; t++)
      for (let j = 0; j < J; j++)
        if (!LEGS.includes(j)) for (let c = 0; c < 3; c++) expect(plan[t * J3 + 3 * j + c]).toBe(glided[t * J3 + 3 * j + c]);
    let lift = 0, slide = 0;
    for (let t = 0; t < F; t++)
      for (const j of ANKLES) {
        lift = Math.max(lift, ankleHeight(ref, t, j) - stand);
        const down = (u: number) => ankleHeight(ref, u, j) < stand + 0.002;
        if (t > 0 && down(t) && down(t - 1)) slide = Math.max(slide, Math.hypot(ref[t * J3 + 3 * j] - ref[(t - 1) * J3 + 3 * j], ref[t * J3 + 3 * j + 2] - ref[(t - 1) * J3 + 3 * j + 2]));
      }
    expect(Math.max(...glided.filter((_, i) => ANKLES.some((j) => i % J3 === 3 * j + 1))) - stand).toBeLessThan(0.01); // the input glides
    expect(lift).toBeGreaterThan(0.04);
    expect(slide).toBeLessThan(1e-3);
    // by the end the feet are under the body, not left behind at the start
    const end = (F - 1) * J3, pelvisZ = ref[end + 2];
    for (const j of ANKLES) expect(Math.abs(ref[end + 3 * j + 2] - pelvisZ)).toBeLessThan(0.35);
    // bones keep their lengths; everything but knees, ankles and feet is the planner's
    for (let t = 0; t < F; t++)
      for (const s of ['left', 'right']) {
        const [hip, knee, ankle, foot] = ['hip', 'knee', 'ankle', 'foot'].map((p) => id(`${s}_${p}`));
        for (const a of [plan, ref]) {
          expect(len(a, t * J3, hip, knee)).toBeCloseTo(len(glided, t * J3, hip, knee), 9);
          expect(len(a, t * J3, knee, ankle)).toBeCloseTo(len(glided, t * J3, knee, ankle), 9);
          expect(len(a, t * J3, ankle, foot)).toBeCloseTo(len(glided, t * J3, ankle, foot), 9);
        }
      }
    // the rest of the IK's copy is the planner's, the whole body bobbing down with the steps (one drop per frame, at most 4.5 cm)
    let deepest = 0;
    for (let t = 0; t < F; t++) {
      const drop = glided[t * J3 + 1] - ref[t * J3 + 1];
      deepest = Math.max(deepest, drop);
      expect(drop).toBeGreaterThanOrEqual(0);
      expect(drop).toBeLessThanOrEqual(0.045 + 1e-9);
      for (let j = 0; j < J; j++) {
        if (LEGS.includes(j)) continue;
        const o = t * J3 + 3 * j;
        expect(ref[o]).toBe(glided[o]);
        expect(ref[o + 1]).toBeCloseTo(glided[o + 1] - drop, 12);
        expect(ref[o + 2]).toBe(glided[o + 2]);
      }
    }
    expect(deepest).toBeGreaterThan(0.01);
  });

  it('a plan that steps on its own legs (the foot up before it moves) keeps them; the same step low over the floor slides and is replaced', () => {
    // the pelvis walks 0.25 m while the left foot takes a 0.3 m step lifted `top` m, moving only once up (as the
    // procedural data's steps do), and the right stays
    const stepping = (top: number) => {
      const plan = frames(F, (t) => (0.25 * Math.min(1, (t + 1) / 15)));
      for (let t = 0; t < F; t++) {
        const u = Math.min(1, (t + 1) / 15), g = Math.min(1, Math.max(0, (u - 0.2) / 0.6));
        const z = 0.3 * g * g * (3 - 2 * g) - 0.25 * u, y = top * Math.sin(Math.PI * u);
        for (const j of [id('left_ankle'), id('left_foot')]) {
          plan[t * J3 + 3 * j + 2] += z;
          plan[t * J3 + 3 * j + 1] += y;
        }
        for (const j of [id('right_ankle'), id('right_foot')]) plan[t * J3 + 3 * j + 2] -= 0.25 * u;
      }
      return plan;
    };
    const own = stepping(0.12), kept = own.slice();
    expect(new FootSteps(skel).apply(kept, F, history, H, J3, 0)).toBe(false);
    expect([...kept]).toEqual([...own]);
    const low = stepping(0);
    expect(new FootSteps(skel).apply(low, F, history, H, J3, 0)).toBe(true);
  });

  it('a pelvis standing still: feet near their place keep the plan\'s own legs; one far off steps back', () => {
    const plant = (dx: number) => {
      const h = history.slice();
      for (const j of [id('left_ankle'), id('left_foot')]) h[(H - 1) * J3 + 3 * j] += dx;
      const plan = frames(F, () => 0), own = plan.slice();
      const stepped = new FootSteps(skel).apply(plan, F, h, H, J3, 0);
      return { h, plan, own, stepped };
    };
    const a = id('left_ankle'), last = (H - 1) * J3 + 3 * a;
    const near = plant(0.02);
    expect(near.stepped).toBe(false);
    expect([...near.plan]).toEqual([...near.own]);
    const far = plant(0.15), end = (F - 1) * J3 + 3 * a;
    expect(far.stepped).toBe(true);
    expect(Math.max(...Array.from({ length: F }, (_, t) => ankleHeight(far.plan, t, a))) - stand).toBeGreaterThan(0.02);
    // back beside the pelvis, at the gait's width (wider than the standing pose's: STEP_WIDTH)
    const gaitX = history[last - 3 * a] + STEP_WIDTH * (skel.rest[3 * id('left_hip')] - skel.rest[0]);
    expect(Math.abs(far.plan[end] - gaitX)).toBeLessThan(0.01);
    // the other foot stays where the history had it, flat on the floor
    const r = id('right_ankle');
    for (let t = 0; t < F; t++) {
      expect(far.plan[t * J3 + 3 * r]).toBeCloseTo(far.h[(H - 1) * J3 + 3 * r], 9);
      expect(ankleHeight(far.plan, t, r)).toBeCloseTo(stand, 9);
    }
  });

  it('a still plan whose foot creeps off the floor: the foot goes back down, a foot lifted higher stays up', () => {
    const a = id('left_ankle'), f = id('left_foot');
    /** the left ankle and foot raised to `top` m above a planted ankle by the plan's last frame */
    const creeping = (top: number) => {
      const plan = frames(F, () => 0);
      for (let t = 0; t < F; t++) {
        const up = stand + (top * (t + 1)) / F - ankleHeight(plan, t, a);
        for (const j of [a, f]) plan[t * J3 + 3 * j + 1] += up;
      }
      return plan;
    };
    const plan = creeping(0.03), own = plan.slice();
    expect(new FootSteps(skel).apply(plan, F, history, H, J3, 0)).toBe(false);
    for (let t = 0; t < F; t++) {
      expect(ankleHeight(plan, t, a)).toBeLessThanOrEqual(stand + 1e-6);
      expect(Math.hypot(plan[t * J3 + 3 * a] - own[t * J3 + 3 * a], plan[t * J3 + 3 * a + 2] - own[t * J3 + 3 * a + 2])).toBeLessThan(1e-6); // straight down
      for (const [p, c] of [['hip', 'knee'], ['knee', 'ankle'], ['ankle', 'foot']]) {
        const l = (x: Float64Array) => len(x, t * J3, id(`left_${p}`), id(`left_${c}`));
        expect(l(plan)).toBeCloseTo(len(frames(1, () => 0), 0, id(`left_${p}`), id(`left_${c}`)), 9);
      }
      for (let j = 0; j < J; j++) {
        if (['left_knee', 'left_ankle', 'left_foot'].includes(skel.jointNames[j])) continue;
        for (let c = 0; c < 3; c++) expect(plan[t * J3 + 3 * j + c]).toBe(own[t * J3 + 3 * j + c]);
      }
    }
    const lifted = creeping(0.1), meant = lifted.slice();
    expect(new FootSteps(skel).apply(lifted, F, history, H, J3, 0)).toBe(false);
    expect([...lifted]).toEqual([...meant]);
  });

  it('groundFeet: the IK\'s copy of a standing plan puts the reference\'s feet on the floor, whatever the plan\'s bones', () => {
    const a = id('left_ankle'), knee = skel.dofNames.indexOf('left_knee_x');
    /**
     * standing with the feet on the floor, the left knee bending until the ankle is `top` m up at the last frame,
     * the pelvis joint 1.5 cm below where the skeleton has it over the hips (the planner's bodies are not the page's)
     */
    const plan = (top: number) => {
      const pose = (bend: number, out: Float64Array) => {
        const h = new Float64Array(skel.defaultPose);
        h[knee] += bend;
        forwardKinematics(skel, [0, skel.rest[1], 0], [1, 0, 0, 0], h, out);
        const drop = out[3 * ANKLES[1] + 1] - stand; // the right foot (unbent) on the floor
        for (let j = 0; j < J; j++) out[3 * j + 1] -= drop;
        return out;
      };
      const out = new Float64Array(F * J3), frame = new Float64Array(J3);
      for (let t = 0; t < F; t++) {
        let lo = 0, hi = 1.5; // the bend that lifts the ankle to its height at t, by bisection
        for (let k = 0; k < 40; k++) {
          const mid = (lo + hi) / 2;
          if (pose(mid, frame)[3 * a + 1] - stand < (top * (t + 1)) / F) lo = mid;
          else hi = mid;
        }
        out.set(pose((lo + hi) / 2, frame), t * J3);
        out[t * J3 + 1] -= 0.015;
      }
      return out;
    };
    const steps = new FootSteps(skel), creeping = plan(0.03);
    expect(steps.apply(creeping, F, history, H, J3, 0)).toBe(false);
    const before = referenceAnkles(creeping), own = creeping.slice();
    // pinned, the left foot is down in the plan, yet the reference sinks both feet 1.5 cm into the floor
    expect(Math.max(...before.flat().map((h) => Math.abs(h - stand)))).toBeGreaterThan(0.012);
    steps.groundFeet(creeping, F, J3, 0);
    for (const [t, h] of referenceAnkles(creeping).entries()) {
      for (const y of h) expect(Math.abs(y - stand)).toBeLessThan(0.006); // measured: up to 5.5 mm where the knee bends most
      for (let j = 0; j < J; j++) {
        if (LEGS.includes(j)) continue; // only knees, ankles and feet change
        for (let c = 0; c < 3; c++) expect(creeping[t * J3 + 3 * j + c]).toBe(own[t * J3 + 3 * j + c]);
      }
    }
    // with two-bone legs (the page's IK) the same plan's feet go on the floor too: the legs reach the ankles as
    // written, so they are not moved by the plan's hip minus the reference's as for bone-by-bone legs
    const twoBone = new FootSteps(skel, { twoBoneLimbs: true }), two = plan(0.03);
    expect(twoBone.apply(two, F, history, H, J3, 0)).toBe(false);
    twoBone.groundFeet(two, F, J3, 0);
    for (const h of referenceAnkles(two, true)) for (const y of h) expect(Math.abs(y - stand)).toBeLessThan(0.006);
    // a foot lifted 10 cm is meant: it stays up
    const lifted = plan(0.1);
    steps.groundFeet(lifted, F, J3, 0);
    expect(Math.max(...referenceAnkles(lifted).map((h) => h[0])) - stand).toBeGreaterThan(0.07);
  });

  it('groundFeet with two-bone legs: a plan standing taller than the body\'s legs reach is lowered until they reach the floor', () => {
    const rise = 0.03;
    // the default pose on the floor, everything above the knees 3 cm higher: the planner's legs are longer than the
    // skeleton's, and its standing pelvis drifts up (to 1.01 m in the page's idle minute, bench/gate-node.mjs --idle)
    const frame = new Float64Array(J3);
    forwardKinematics(skel, [0, skel.rest[1], 0], [1, 0, 0, 0], skel.defaultPose, frame);
    const down = frame[3 * ANKLES[0] + 1] - stand;
    for (let j = 0; j < J; j++) frame[3 * j + 1] += LEGS.includes(j) ? -down : rise - down;
    const plan = new Float64Array(F * J3);
    for (let t = 0; t < F; t++) plan.set(frame, t * J3);
    const steps = new FootSteps(skel, { twoBoneLimbs: true });
    expect(steps.apply(plan, F, history, H, J3, 0)).toBe(false);
    // as planned, the reference's straight legs end over the floor
    expect(Math.min(...referenceAnkles(plan, true).flat()) - stand).toBeGreaterThan(0.02);
    const pelvis = plan[1];
    steps.groundFeet(plan, F, J3, 0);
    for (const h of referenceAnkles(plan, true)) for (const y of h) expect(Math.abs(y - stand)).toBeLessThan(0.005); // measured: 3.3 mm
    expect(plan[1]).toBeLessThan(pelvis - 0.02);
  });

  it('ground: a plan floating up or sinking through the floor is put on it, its posture kept', () => {
    const steps = new FootSteps(skel);
    // frames sunk by up to 0.5 m and floating up to 1.45 m (the page's plans rose 0.3 m in 14 s); one foot lifted 8 cm
    const plan = frames(F, () => 0), drift = (t: number) => 0.05 * (t - 10);
    for (let t = 0; t < F; t++) {
      for (let j = 0; j < J; j++) plan[t * J3 + 3 * j + 1] += drift(t);
      for (const j of [id('right_ankle'), id('right_foot')]) plan[t * J3 + 3 * j + 1] += 0.08;
    }
    const before = plan.slice();
    steps.ground(plan, F, J3, 0);
    for (let t = 0; t < F; t++) {
      const [l, r] = ANKLES.map((j) => ankleHeight(plan, t, j));
      expect(Math.min(l, r)).toBeCloseTo(stand, 12);
      expect(r - l).toBeCloseTo(0.08, 12); // the lifted foot stays lifted
      const dy = plan[t * J3 + 1] - before[t * J3 + 1];
      for (let j = 0; j < J; j++) {
        expect(plan[t * J3 + 3 * j]).toBe(before[t * J3 + 3 * j]);
        expect(plan[t * J3 + 3 * j + 1] - before[t * J3 + 3 * j + 1]).toBeCloseTo(dy, 12);
        expect(plan[t * J3 + 3 * j + 2]).toBe(before[t * J3 + 3 * j + 2]);
      }
    }
  });

  it('two people per frame: only the reactor\'s legs change', () => {
    const both = (a: Float64Array, n: number) => {
      const out = new Float64Array(n * 2 * J3);
      for (let t = 0; t < n; t++) {
        standing(3, 3, out, t * 2 * J3); // the actor
        out.set(a.subarray(t * J3, (t + 1) * J3), t * 2 * J3 + J3);
      }
      return out;
    };
    const plan = both(frames(F, (t) => (speed * (t + 1)) / fps), F), before = plan.slice();
    new FootSteps(skel).apply(plan, F, both(history, H), H, 2 * J3, J3);
    for (let t = 0; t < F; t++) for (let i = 0; i < J3; i++) expect(plan[t * 2 * J3 + i]).toBe(before[t * 2 * J3 + i]); // the actor
    expect(plan.some((v, i) => v !== before[i])).toBe(true);
  });
});
