// The browser planner's pure parts against their Python twins: the feature
// representation (fixture from training/humanx/planner/representation.py, written by
// scripts/make-planner-fixtures.py), the DDIM timesteps, and the IK that turns
// planned joint positions into the physics reference (checked through src/core/fk.ts).
import { readFileSync } from 'node:fs';
import { describe, expect, test } from 'vitest';
import { forwardKinematics } from '../../src/core/fk';
import { parseSkeletonText } from '../../src/core/skeleton';
import { PoseIk } from '../../src/planner/ik';
import { Representation } from '../../src/planner/representation';
import { gaussianNoise } from '../../src/planner/sampler';
import { ddimTimesteps, parseSidecar, parseSidecarText, SidecarError } from '../../src/planner/sidecar';

const read = (p: string) => readFileSync(new URL(p, import.meta.url), 'utf8');
const skel = parseSkeletonText(read('../../public/models/skeleton.json'), 'skeleton.json');
const fx = JSON.parse(read('./planner-representation.fixture.json'));
const f32 = (b64: string) => {
  const b = Buffer.from(b64, 'base64');
  return new Float32Array(b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength));
};

/** A sidecar for the representation tests: the layout comes from the fixture's Python LAYOUT via a real planner.json. */
function sidecarFor(dim: number) {
  const files = ['../../public/models/planner.json', './planner-sidecar.fixture.json'];
  for (const f of files) {
    try {
      const sc = parseSidecarText(read(f), f);
      if (sc.dim === dim) return sc;
    } catch (e) {
      if (!(e as NodeJS.ErrnoException).code) throw e;
    }
  }
  throw new Error(`no planner.json with ${dim} features (looked at ${files.join(', ')})`);
}

const sc = sidecarFor(fx.dim);
const rep = new Representation(sc, skel);
const maxDiff = (a: ArrayLike<number>, b: ArrayLike<number>) => {
  expect(a.length).toBe(b.length);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
};

describe('planner representation (twin of representation.py)', () => {
  const T = fx.H + fx.F;
  const world = f32(fx.arrays.world);

  test('canonical transform of the last history frame equals Python', () => {
    const tf = rep.transform(world, fx.H - 1);
    expect(tf.x).toBeCloseTo(fx.tf[0], 5);
    expect(tf.z).toBeCloseTo(fx.tf[1], 5);
    expect(tf.yaw).toBeCloseTo(fx.tf[2], 5);
  });

  test('features equal Python to 1e-4 (every slot, field included)', () => {
    const tf = rep.transform(world, fx.H - 1);
    const feats = rep.encode(world, T, tf);
    expect(maxDiff(feats, f32(fx.arrays.features))).toBeLessThan(1e-4);
    // the window is a handshake: the interaction field must have fired somewhere, so it was really compared
    const [f0, f1] = sc.layout.field;
    let on = 0;
    for (let t = 0; t < T; t++) for (let i = f0; i < f1; i++) on += feats[t * sc.dim + i];
    expect(on).toBeGreaterThan(0);
  });

  test('recover(encode(x)) = x and equals Python recover', () => {
    const tf = rep.transform(world, fx.H - 1);
    const back = rep.recover(rep.encode(world, T, tf), T, tf);
    expect(maxDiff(back, world)).toBeLessThan(1e-5);
    expect(maxDiff(back, f32(fx.arrays.recovered))).toBeLessThan(1e-5);
  });

  test('normalise and denormalise are inverse and use the sidecar statistics', () => {
    const x = Float32Array.from({ length: 2 * sc.dim }, (_, i) => Math.sin(i));
    const z = rep.normalise(x.slice());
    expect((x[0] - sc.mean[0]) / sc.std[0]).toBeCloseTo(z[0], 5);
    expect(maxDiff(rep.denormalise(z), x)).toBeLessThan(1e-5);
  });
});

describe('anchorReactor: a plan starts where the history leaves off', () => {
  test('the reactor moved rigidly over the floor to the history\'s last frame plus its step; its motion, heights and the actor kept', () => {
    const H = fx.H, F = fx.F, f = rep.frameSize, J3 = skel.nJoints * 3, r = sc.people.reactor * J3, a = sc.people.actor * J3;
    const world = f32(fx.arrays.world);
    const history = world.slice(0, H * f);
    // a plan whose first frame sits 3 cm / −2 cm off where the history's reactor is heading
    const future = Float64Array.from(world.subarray(H * f, (H + F) * f));
    for (let o = r; o < future.length; o += f) for (let j = 0; j < J3; j += 3) (future[o + j] += 0.03), (future[o + j + 2] -= 0.02);
    const before = future.slice();
    rep.anchorReactor(future, history, H);
    const last = (H - 1) * f + r;
    expect(future[r]).toBeCloseTo(2 * history[last] - history[last - f], 6);
    expect(future[r + 2]).toBeCloseTo(2 * history[last + 2] - history[last + 2 - f], 6);
    const dx = future[r] - before[r], dz = future[r + 2] - before[r + 2];
    expect(Math.hypot(dx, dz)).toBeGreaterThan(0.02);
    for (let t = 0; t < F; t++)
      for (let j = 0; j < J3; j += 3) {
        const o = t * f + r + j;
        expect(future[o] - before[o]).toBeCloseTo(dx, 9);
        expect(future[o + 1]).toBe(before[o + 1]);
        expect(future[o + 2] - before[o + 2]).toBeCloseTo(dz, 9);
        expect(future[t * f + a + j]).toBe(before[t * f + a + j]);
      }
  });
});

describe('planner.json', () => {
  test('DDIM timesteps match the exported ones', () => {
    const diff = sc.raw.diffusion as { timesteps: number[]; steps: number; T: number };
    expect(ddimTimesteps(diff.T, diff.steps)).toEqual(diff.timesteps);
    // Python: sorted({round(i * 9 / 3) ...}) and {round(i * 9 / 4)} with half-to-even rounding
    expect(ddimTimesteps(10, 4)).toEqual([9, 6, 3, 0]);
    expect(ddimTimesteps(10, 5)).toEqual([9, 7, 4, 2, 0]);
    expect(ddimTimesteps(10, 1)).toEqual([9]);
  });

  test('a broken sidecar names the file and the problem', () => {
    const raw = JSON.parse(JSON.stringify(sc.raw));
    raw.normalisation.std = raw.normalisation.std.slice(1);
    expect(() => parseSidecar(raw, 'planner.json')).toThrow(SidecarError);
    expect(() => parseSidecar(raw, 'planner.json')).toThrow(/planner\.json: normalisation\.std must be/);
    expect(() => parseSidecarText('{', 'x/planner.json')).toThrow(/x\/planner\.json: not valid JSON/);
  });
});

describe('IK: FK(IK(positions)) ≈ positions', () => {
  // deterministic pseudo-random hinge angles inside the limits
  let s = 12345;
  const rnd = () => ((s = (s * 1103515245 + 12345) & 0x7fffffff) / 0x7fffffff);
  const randomPose = (scale: number) => {
    const h = new Float64Array(skel.nHinges);
    for (let i = 0; i < skel.nHinges; i++) {
      const lo = skel.limits[2 * i], hi = skel.limits[2 * i + 1], d = skel.defaultPose[i];
      h[i] = Math.min(hi, Math.max(lo, d + scale * (lo + rnd() * (hi - lo) - d)));
    }
    return h;
  };
  const ik = new PoseIk(skel);
  const size = 7 + skel.nHinges;

  // scale: hinges drawn from that fraction of each range around the standing default (beyond ~0.6, twist
  // ambiguities along the arm chains leave errors of several cm: see the report in src/planner/README.md)
  test.each([0.25, 0.5])('random in-limit poses (scale %s) round-trip within 1 cm', (scale) => {
    let worst = 0;
    for (let n = 0; n < 40; n++) {
      const yaw = rnd() * 6.28;
      const q = [Math.cos(yaw / 2), 0, Math.sin(yaw / 2), 0];
      const root = [rnd() * 2 - 1, 0.9 + rnd() * 0.1, rnd() * 2 - 1];
      const pos = new Float64Array(3 * skel.nJoints);
      forwardKinematics(skel, root, q, randomPose(scale), pos);
      const ref = new Float64Array(size);
      ik.solve(pos, 0, ref, 0);
      const back = new Float64Array(3 * skel.nJoints);
      forwardKinematics(skel, ref.subarray(0, 3), ref.subarray(3, 7), ref.subarray(7), back);
      worst = Math.max(worst, maxDiff(back, pos));
      for (let i = 0; i < skel.nHinges; i++) {
        expect(ref[7 + i]).toBeGreaterThanOrEqual(skel.limits[2 * i] - 1e-12);
        expect(ref[7 + i]).toBeLessThanOrEqual(skel.limits[2 * i + 1] + 1e-12);
      }
    }
    expect(worst).toBeLessThan(0.01);
  });

  test('out-of-limit targets are clipped, not followed', () => {
    const h = new Float64Array(skel.defaultPose);
    const knee = skel.dofNames.indexOf('left_knee_x');
    h[knee] = -1.0; // knees do not bend backwards (limit lo = 0)
    const pos = new Float64Array(3 * skel.nJoints);
    forwardKinematics(skel, [0, 0.95, 0], [1, 0, 0, 0], h, pos);
    const ref = new Float64Array(size);
    ik.solve(pos, 0, ref, 0);
    for (let i = 0; i < skel.nHinges; i++) {
      expect(ref[7 + i]).toBeGreaterThanOrEqual(skel.limits[2 * i] - 1e-12);
      expect(ref[7 + i]).toBeLessThanOrEqual(skel.limits[2 * i + 1] + 1e-12);
    }
  });
});

describe('initial noise', () => {
  test('plans seeded 1, 2, 3, … get independent standard normal noise, down to the first value', () => {
    const seeds = 400, n = 8;
    const draws = Array.from({ length: seeds }, (_, i) => gaussianNoise(n, i + 1));
    for (let k = 0; k < n; k++) {
      const v = draws.map((d) => d[k]);
      const mean = v.reduce((a, b) => a + b, 0) / seeds;
      const variance = v.reduce((a, b) => a + (b - mean) ** 2, 0) / seeds;
      // value k of consecutive seeds: lag-1 correlation across plans
      let c = 0;
      for (let i = 1; i < seeds; i++) c += (v[i] - mean) * (v[i - 1] - mean);
      c /= (seeds - 1) * variance;
      expect(Math.abs(mean)).toBeLessThan(0.2); // 4 standard errors
      expect(variance).toBeGreaterThan(0.75);
      expect(variance).toBeLessThan(1.3);
      expect(Math.abs(c)).toBeLessThan(0.2);
    }
    expect(gaussianNoise(n, 7)).toEqual(gaussianNoise(n, 7));
  });
});
