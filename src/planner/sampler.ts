/**
 * The DDIM (eta 0) loop around one denoiser call, the twin of export.ort_plan
 * in training/humanx/planner/export.py. Classifier-free guidance runs the
 * prompted and the unprompted call as one batch-2 call.
 */

import { ddimTimesteps, type PlannerSidecar } from './sidecar';

/** One denoiser call on a batch: inputs as export.py's signature, returns x0 (B × F × D). */
export type Denoiser = (feeds: {
  x_t: Float32Array;
  history: Float32Array;
  timestep: Float32Array;
  text: Float32Array;
  text_mask: Float32Array;
  batch: number;
}) => Promise<Float32Array>;

export interface SampleInput {
  /** normalised history features, H × D */
  history: Float32Array;
  /** prompt embedding (textDim) or null: unprompted (mask 0, zero text, no guidance) */
  text: Float32Array | null;
  /** initial noise x_T, F × D (consumed: overwritten) */
  noise: Float32Array;
  steps: number;
}

/** → normalised clean future, F × D. */
export async function ddimSample(sc: PlannerSidecar, denoise: Denoiser, input: SampleInput): Promise<Float32Array> {
  const ts = ddimTimesteps(sc.T, input.steps);
  const n = sc.future * sc.dim;
  const guided = input.text !== null && sc.cfgScale !== 1;
  const batch = guided ? 2 : 1;
  const text = new Float32Array(batch * sc.textDim);
  const mask = new Float32Array(batch);
  if (input.text) {
    text.set(input.text);
    if (guided) text.set(input.text, sc.textDim);
    mask[0] = 1; // the second row of a guided pair is the unprompted call
  }
  const history = new Float32Array(batch * sc.history * sc.dim);
  for (let b = 0; b < batch; b++) history.set(input.history, b * input.history.length);
  const x_t = new Float32Array(batch * n);
  const x = input.noise;
  let x0 = new Float32Array(n);
  for (let k = 0; k < ts.length; k++) {
    const t = ts[k];
    for (let b = 0; b < batch; b++) x_t.set(x, b * n);
    const out = await denoise({ x_t, history, timestep: new Float32Array(batch).fill(t), text, text_mask: mask, batch });
    if (guided) for (let i = 0; i < n; i++) x0[i] = out[n + i] + sc.cfgScale * (out[i] - out[n + i]);
    else x0 = out.slice(0, n);
    if (k === ts.length - 1) return x0;
    const a = sc.alphasCumprod[t], ap = sc.alphasCumprod[ts[k + 1]];
    const sa = Math.sqrt(a), s1a = Math.sqrt(1 - a), sap = Math.sqrt(ap), s1ap = Math.sqrt(1 - ap);
    for (let i = 0; i < n; i++) x[i] = sap * x0[i] + (s1ap * (x[i] - sa * x0[i])) / s1a;
  }
  return x0;
}

/**
 * Standard normal samples (Box–Muller) from a seeded xorshift generator, so a plan can be replayed.
 *
 * The seed is hashed first (murmur3's finaliser): the page seeds plans 1, 2, 3, … and xorshift
 * started from small, close seeds gives small, close first draws — the first noise values were
 * +4 σ in every early plan and moved together from plan to plan (the pelvis features of the first
 * planned frame), a shared bias that made the calm reactor walk off.
 */
export function gaussianNoise(n: number, seed: number, out = new Float32Array(n)): Float32Array {
  let s = seed >>> 0;
  s = Math.imul(s ^ (s >>> 16), 0x85ebca6b);
  s = Math.imul(s ^ (s >>> 13), 0xc2b2ae35);
  s = (s ^ (s >>> 16)) >>> 0 || 0x9e3779b9;
  const uniform = () => {
    s ^= s << 13;
    s >>>= 0;
    s ^= s >>> 17;
    s ^= s << 5;
    s >>>= 0;
    return (s + 0.5) / 4294967296;
  };
  for (let i = 0; i < n; i += 2) {
    const r = Math.sqrt(-2 * Math.log(uniform())), th = 2 * Math.PI * uniform();
    out[i] = r * Math.cos(th);
    if (i + 1 < n) out[i + 1] = r * Math.sin(th);
  }
  return out;
}
