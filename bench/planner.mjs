// Planner figures for `npm run bench` (called by bench/page.mjs): what the closed loop
// costs in the page, measured through window.humanx, and what a first visit downloads
// before the reactor's first reaction. Writes the planner section of docs/benchmarks.md.
import { readFileSync, writeFileSync, existsSync } from 'node:fs';
import { join } from 'node:path';
import { gzipSync } from 'node:zlib';
import { ROOT } from '../tests/e2e/harness.mjs';
import { pct, r } from './stats.mjs';

const MB = (b) => r(b / 2 ** 20, 2);

/**
 * A first visit (fresh browser context, empty cache) with a preset prompt set at once:
 * every file fetched until the first plan is followed, each counted once, as served and
 * gzip-compressed (what a compressing host sends; `vite preview` serves uncompressed).
 * Sizes are those of the files in dist/ (a response body consumed by streaming WASM
 * compilation cannot be read back).
 */
export async function firstReaction(browser, url, preset) {
  const context = await browser.newContext({ viewport: { width: 960, height: 540 } });
  const page = await context.newPage();
  const urls = new Set();
  // dedicated workers' fetches (planner model, the WASM runtimes) are reported here too
  page.on('request', (req) => urls.add(new URL(req.url()).pathname));
  const t0 = Date.now();
  await page.goto(url);
  await page.waitForFunction(() => !!window.humanx?.ready);
  await page.evaluate(async (p) => {
    await window.humanx.ready;
    void window.humanx.setPrompt(p);
  }, preset);
  await page.waitForFunction(() => window.humanx.state().planner.plansMade > 0, null, { timeout: 120_000, polling: 100 });
  const seconds = (Date.now() - t0) / 1000;
  const s = await page.evaluate(() => window.humanx.state());
  await context.close();
  const files = [...urls].map((path) => {
    const file = join(ROOT, 'dist', path === '/' ? 'index.html' : decodeURIComponent(path));
    if (!existsSync(file)) return null;
    const body = readFileSync(file);
    return { url: path, bytes: body.length, gzip: gzipSync(body).length };
  }).filter(Boolean);
  const sum = (k) => files.reduce((a, f) => a + f[k], 0);
  const largest = [...files].sort((a, b) => b.bytes - a.bytes).slice(0, 4).map((f) => `${f.url.split('/').pop()} ${MB(f.bytes)} MB (gzip ${MB(f.gzip)})`);
  return {
    seconds_to_first_plan: r(seconds, 1), files: files.length, served_MB: MB(sum('bytes')), gzip_MB: MB(sum('gzip')), largest,
    text_encoder_fetched: files.some((f) => f.url.includes('text-encoder')), prompt_source: s.promptState.source,
  };
}

/** Per-plan samples (window.humanx.plannerStats) → the benchmark's figures. F, fps: frames per plan and rate. */
export function summarizePlanner(samples, { F, fps, stride, backend }) {
  const p50 = pct(samples.totalMs, 50);
  const sim = samples.simTime[1] - samples.simTime[0];
  return {
    plans: samples.totalMs.length, backend, stride,
    plan_ms_worker: { p50: r(p50, 1), p95: r(pct(samples.totalMs, 95), 1) },
    plan_ms_wall: { p50: r(pct(samples.wallMs, 50), 1), p95: r(pct(samples.wallMs, 95), 1) },
    plan_ms_parts_p50: { sample: r(pct(samples.sampleMs, 50), 1), ik: r(pct(samples.ikMs, 50), 1) },
    ddim_steps: { min: Math.min(...samples.steps), p50: pct(samples.steps, 50), max: Math.max(...samples.steps) },
    plan_age_at_use_ms: { p50: r(1000 * pct(samples.ageAtUse, 50), 0), p95: r(1000 * pct(samples.ageAtUse, 95), 0) },
    // seconds of motion in one plan per second of worker compute (all F frames, and the stride actually used)
    realtime_factor: r(F / fps / (p50 / 1000), 1),
    realtime_factor_used: r(stride / fps / (p50 / 1000), 1),
    plans_per_sim_second: r(samples.totalMs.length / sim, 2),
  };
}

export function updatePlannerDocs(b) {
  const file = join(ROOT, 'docs/benchmarks.md');
  const start = '<!-- bench:planner:start -->', end = '<!-- bench:planner:end -->';
  const p = b.planner, f = b.first;
  const section = `${start}
## Planner in the page (closed loop)

\`npm run bench\`: the same ${b.scenario_s} s scenario with the planner driving the reactor (prompts switched
between presets), measured through \`window.humanx.plannerStats()\`; "worker ms" is one full plan in the
planner worker (features, ${p.ddim_steps.max}-step DDIM at most, IK of the reactor's 40 frames), "wall" adds the
messaging and waiting on the main thread. The planner degrades (a longer stride, then fewer DDIM steps)
when plans eat the stride's period. Last run ${b.date}, ${b.machine}; backend ${p.backend}.

| figure | value |
|---|---|
| full plan, worker ms p50 / p95 (goal ≤ 15, stretch ≤ 8) | ${p.plan_ms_worker.p50} / ${p.plan_ms_worker.p95} |
| full plan, wall ms request → arrival p50 / p95 | ${p.plan_ms_wall.p50} / ${p.plan_ms_wall.p95} |
| of which DDIM / IK, worker ms p50 | ${p.plan_ms_parts_p50.sample} / ${p.plan_ms_parts_p50.ik} |
| DDIM steps in use min / p50 / max | ${p.ddim_steps.min} / ${p.ddim_steps.p50} / ${p.ddim_steps.max} |
| plan age at use p50 / p95 (goal p95 ≤ 100 ms) | ${p.plan_age_at_use_ms.p50} / ${p.plan_age_at_use_ms.p95} ms |
| planning real-time factor (s of motion per s of compute: 40 frames / stride frames) | ${p.realtime_factor}× / ${p.realtime_factor_used}× |
| plans per simulated second (${p.plans} plans) | ${p.plans_per_sim_second} |
| main-thread JS ms per frame, everything running, p50 / p95 (goal ≤ 8) | ${b.main_thread_js_ms_per_frame.p50} / ${b.main_thread_js_ms_per_frame.p95} |
| main-thread script ms per frame, all tasks (frame, planner timer, worker messages; CDP ScriptDuration / frames) | ${b.main_thread_all_script_ms_per_frame} |
| main thread busy (CDP TaskDuration / wall; SwiftShader's GL calls included) | ${Math.round(100 * b.main_thread_busy_share)} % |
| first visit, preset prompt: bytes before the first reaction, served / gzip (goal ≤ 30 MB compressed) | ${f.served_MB} / ${f.gzip_MB} MB in ${f.files} files |
| largest downloads | ${f.largest.join('; ')} |
| text encoder fetched before the first reaction | ${f.text_encoder_fetched ? 'yes (a bug: presets must not need it)' : 'no'} |
| first visit to first plan (wall) | ${f.seconds_to_first_plan} s |
${end}`;
  let text = existsSync(file) ? readFileSync(file, 'utf8') : '# Benchmarks\n';
  if (text.includes(start) && text.includes(end)) text = text.slice(0, text.indexOf(start)) + section + text.slice(text.indexOf(end) + end.length);
  else text = `${text.trimEnd()}\n\n${section}\n`;
  writeFileSync(file, text);
}
