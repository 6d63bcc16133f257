// The page's IK with two-bone limbs gives back the procedural data's leg and arm angles from joint positions alone.
// The tracking policy learnt those angles; solved bone by bone, the twists that positions leave open came out
// different, and through the page's IK the policy fell in walks it tracks from the data's own angles
// (src/planner/ik.ts, TwoBoneLimbs). Fixture: python scripts/make-ik-fixture.py.
import { readFileSync } from 'node:fs';
import { describe, expect, test } from 'vitest';
import { forwardKinematics } from '../../src/core/fk';
import { referenceFrameSize } from '../../src/core/protocol';
import { parseSkeletonText } from '../../src/core/skeleton';
import { PoseIk } from '../../src/planner/ik';

const read = (p: string) => readFileSync(new URL(p, import.meta.url), 'utf8');
const skel = parseSkeletonText(read('../../public/models/skeleton.json'), 'skeleton.json');
const fx: { frames: { clip: string; pos: number[]; hinges: number[] }[] } = JSON.parse(read('./ik-limbs.fixture.json'));
const LIMB = /^(left|right)_(hip|knee|ankle|foot|shoulder|elbow)_/;
const DEG = 180 / Math.PI;

/** Per frame, the hinge angles PoseIk solves from the fixture's positions. */
function solved(ik: PoseIk): Float64Array[] {
  return fx.frames.map((f) => {
    const out = new Float64Array(referenceFrameSize(skel.nHinges));
    ik.solve(f.pos, 0, out, 0);
    return out;
  });
}

/** Mean and largest |angle − the data's| over the limbs' hinges, degrees. */
function limbError(refs: Float64Array[]): { mean: number; max: number } {
  let sum = 0, n = 0, max = 0;
  refs.forEach((r, t) =>
    skel.dofNames.forEach((name, i) => {
      if (!LIMB.test(name)) return;
      const d = Math.abs(Math.atan2(Math.sin(r[7 + i] - fx.frames[t].hinges[i]), Math.cos(r[7 + i] - fx.frames[t].hinges[i]))) * DEG;
      sum += d;
      n++;
      max = Math.max(max, d);
    }),
  );
  return { mean: sum / n, max };
}

describe('PoseIk with two-bone limbs', () => {
  test("gives back the data's leg and arm angles (bone by bone it does not)", () => {
    const limbs = limbError(solved(new PoseIk(skel, { twoBoneLimbs: true })));
    const boneByBone = limbError(solved(new PoseIk(skel)));
    console.log(`limb hinges off the data's: two-bone mean ${limbs.mean.toFixed(2)}° max ${limbs.max.toFixed(1)}°, bone by bone mean ${boneByBone.mean.toFixed(2)}° max ${boneByBone.max.toFixed(1)}°`);
    expect(limbs.mean).toBeLessThan(0.3);
    expect(limbs.max).toBeLessThan(5);
    expect(boneByBone.mean).toBeGreaterThan(1);
  });

  test('its angles put the joints back where they were', () => {
    let worst = 0;
    const p = new Float64Array(3 * skel.nJoints);
    solved(new PoseIk(skel, { twoBoneLimbs: true })).forEach((r, t) => {
      forwardKinematics(skel, [r[0], r[1], r[2]], [r[3], r[4], r[5], r[6]], r.subarray(7), p);
      const want = fx.frames[t].pos;
      for (let j = 0; j < skel.nJoints; j++) worst = Math.max(worst, Math.hypot(p[3 * j] - want[3 * j], p[3 * j + 1] - want[3 * j + 1], p[3 * j + 2] - want[3 * j + 2]));
    });
    console.log(`largest joint position error ${(100 * worst).toFixed(2)} cm`);
    expect(worst).toBeLessThan(0.01);
  });
});
