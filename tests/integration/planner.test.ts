// The shipped planner.onnx in onnxruntime-web (WASM, the page's runtime) with the
// browser's DDIM loop gives the same plans as Python (export.ort_plan on native
// onnxruntime) for the same inputs and noise. Fixture: scripts/make-planner-fixtures.py.
// PLANNER_MODEL=path/planner.onnx checks another export (its fixture must be regenerated).
import { createHash } from 'node:crypto';
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { beforeAll, describe, expect, test } from 'vitest';
import { forwardKinematics } from '../../src/core/fk';
import { parseSkeletonText } from '../../src/core/skeleton';
import { ddimSample } from '../../src/planner/sampler';
import { parseSidecarText } from '../../src/planner/sidecar';
import { PlannerEngine } from '../../workers/planner/engine';

const root = resolve(__dirname, '../..');
const modelPath = process.env.PLANNER_MODEL ?? resolve(root, 'public/models/planner.onnx');
const model = new Uint8Array(readFileSync(modelPath));
const sidecar = parseSidecarText(readFileSync(modelPath.replace(/\.onnx$/, '.json'), 'utf8'), 'planner.json');
const skel = parseSkeletonText(readFileSync(resolve(root, 'public/models/skeleton.json'), 'utf8'), 'skeleton.json');
const fx = JSON.parse(readFileSync(resolve(__dirname, 'planner-parity.fixture.json'), 'utf8'));
const rfx = JSON.parse(readFileSync(resolve(root, 'tests/unit/planner-representation.fixture.json'), 'utf8'));
const f32 = (b64: string) => {
  const b = Buffer.from(b64, 'base64');
  return new Float32Array(b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength));
};
const maxDiff = (a: ArrayLike<number>, b: ArrayLike<number>) => {
  expect(a.length).toBe(b.length);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
};

let engine: PlannerEngine;
beforeAll(async () => {
  engine = await PlannerEngine.create({ model, modelFile: modelPath, sidecar, skeleton: skel, threads: 1 });
});

describe('planner.onnx in onnxruntime-web = Python', () => {
  test('the fixture was made from this model', () => {
    const sha = createHash('sha256').update(model).digest('hex');
    expect(sha, `fixture is stale for ${modelPath}: run python scripts/make-planner-fixtures.py`).toBe(fx.model_sha256);
    expect(fx.steps).toBe(sidecar.steps);
  });

  test.each(['prompted', 'unprompted'] as const)('%s plan (full DDIM loop) matches', async (which) => {
    const x = await ddimSample(sidecar, engine.denoise, {
      history: f32(fx.arrays.history), text: which === 'prompted' ? f32(fx.arrays.text) : null,
      noise: f32(fx.arrays.x_T), steps: fx.steps,
    });
    const expected = f32(fx.arrays[which]);
    expect(maxDiff(x, expected)).toBeLessThan(fx.tolerance);
    // the plan is not trivially the noise or zero
    expect(maxDiff(expected, f32(fx.arrays.x_T))).toBeGreaterThan(0.1);
  });
});

describe('PlannerEngine.plan on a real history', () => {
  test('plans both people in world coordinates and a reference the physics accepts', async () => {
    const H = sidecar.history, frame = 2 * skel.nJoints * 3;
    const history = f32(rfx.arrays.world).slice(0, H * frame);
    const res = await engine.plan({ history, text: null, steps: sidecar.steps, seed: 3 });
    expect(res.future.length).toBe(sidecar.future * frame);
    expect(res.reference.length).toBe(sidecar.future * (7 + skel.nHinges));
    expect(res.reference.every(Number.isFinite)).toBe(true);
    // the first planned reactor pelvis continues from the last history frame (same place, not the origin)
    const r = sidecar.people.reactor * skel.nJoints * 3;
    const last = history.subarray((H - 1) * frame + r, (H - 1) * frame + r + 3);
    expect(Math.hypot(res.future[r] - last[0], res.future[r + 2] - last[2])).toBeLessThan(0.5);
    // anchored (Representation.anchorReactor): over the floor, exactly the last frame plus its step
    const prev = history.subarray((H - 2) * frame + r, (H - 2) * frame + r + 3);
    expect(res.future[r]).toBeCloseTo(2 * last[0] - prev[0], 5);
    expect(res.future[r + 2]).toBeCloseTo(2 * last[2] - prev[2], 5);
    // the reactor's legs are FootSteps' (feet flat: each foot joint sits its rest height above its ankle)
    for (const side of ['left', 'right']) {
      const a = skel.jointNames.indexOf(`${side}_ankle`), f = skel.jointNames.indexOf(`${side}_foot`);
      for (let t = 0; t < sidecar.future; t++) {
        const o = t * frame + r;
        expect(res.future[o + 3 * f + 1] - res.future[o + 3 * a + 1]).toBeCloseTo(skel.offsets[3 * f + 1], 9);
      }
    }
    // the reference reproduces the planned reactor (FK of every frame; odd frames are interpolated, not solved,
    // and must be as good). The fixture's body is not skeleton.json's, so bone lengths alone leave centimetres.
    const size = 7 + skel.nHinges, fk = new Float64Array(3 * skel.nJoints), err = [0, 0];
    for (let t = 0; t < sidecar.future; t++) {
      const ref = res.reference.subarray(t * size, (t + 1) * size);
      forwardKinematics(skel, ref.subarray(0, 3), ref.subarray(3, 7), ref.subarray(7), fk);
      for (let j = 0; j < skel.nJoints; j++) {
        const o = t * frame + r + 3 * j;
        err[t % 2] += Math.hypot(fk[3 * j] - res.future[o], fk[3 * j + 1] - res.future[o + 1], fk[3 * j + 2] - res.future[o + 2]) / (skel.nJoints * sidecar.future / 2);
      }
    }
    console.log(`reference FK vs planned joints, mean m: solved frames ${err[0].toFixed(4)}, interpolated ${err[1].toFixed(4)}`);
    expect(err[0]).toBeLessThan(0.12);
    expect(err[1]).toBeLessThan(err[0] + 0.01);
    // the same seed replays the same plan
    console.log("plan ms", JSON.stringify(res.ms));
    const again = await engine.plan({ history, text: null, steps: sidecar.steps, seed: 3 });
    console.log("plan ms", JSON.stringify(again.ms));
    expect(maxDiff(again.future, res.future)).toBe(0);
  });
});
