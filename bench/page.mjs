#!/usr/bin/env node
// Page benchmark: the built page in headless Debian Chromium, measured only
// through window.humanx while the actor walks into the reactor and back and
// plays gestures, with the planner driving the reactor and the prompt switching
// between presets; plus a first visit's downloads (bench/planner.mjs). Prints
// one JSON object and updates the browser-runtime and planner sections of
// docs/benchmarks.md.
//   npm run bench               ~2 min: 60 s scenario
//   npm run bench -- --long     adds the JS heap after 10 min
//   HUMANX_SKIP_BUILD=1 ...     reuse an existing dist/
//   HUMANX_TRACKER=policy ...   the scenario with the tracking policy instead of the page's default tracker
import { readFileSync, writeFileSync, existsSync } from 'node:fs';
import { cpus } from 'node:os';
import { join } from 'node:path';
import { ROOT, build, launch, open, serve } from '../tests/e2e/harness.mjs';
import { firstReaction, summarizePlanner, updatePlannerDocs } from './planner.mjs';
import { pct, r } from './stats.mjs';

const LONG = process.argv.includes('--long');
const SCENARIO_S = 60;
const LONG_S = 600;

const sleep = (ms) => new Promise((res) => setTimeout(res, ms));

/** Main-thread totals since the page opened (CDP): ScriptDuration and TaskDuration, s. */
async function mainThread(cdp) {
  const m = Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((x) => [x.name, x.value]));
  return { script: m.ScriptDuration, task: m.TaskDuration };
}

async function heap(page, cdp) {
  const m = Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((x) => [x.name, x.value]));
  return { usedMB: r(m.JSHeapUsedSize / 2 ** 20, 1), totalMB: r(m.JSHeapTotalSize / 2 ** 20, 1) };
}

/** Walks the actor into the reactor and back, with gestures and matching preset prompts, for `seconds`. */
async function scenario(page, seconds) {
  const moves = [
    () => window.humanx.walkTo(0, 0.2),
    () => window.humanx.playGesture('push') || window.humanx.setPrompt('react to my push'),
    () => window.humanx.walkTo(0.6, 1.4),
    () => window.humanx.playGesture('wave') || window.humanx.setPrompt('wave back'),
    () => window.humanx.walkTo(0, 1.5),
    () => window.humanx.playGesture('offer') || window.humanx.setPrompt('shake my hand'),
  ];
  const seen = { maxActorContacts: 0, minReactorHeadY: Infinity, policyMs: [], policySteps: 0, samples: 0 };
  const t0 = Date.now();
  for (let i = 0; Date.now() - t0 < seconds * 1000; i++) {
    await page.evaluate(moves[i % moves.length]);
    for (let k = 0; k < 8 && Date.now() - t0 < seconds * 1000; k++) {
      await sleep(500);
      const s = await page.evaluate(() => {
        const x = window.humanx.state();
        return { c: x.contacts.reactorActor, head: x.reactor.joints[15][1], tracker: x.tracker };
      });
      seen.samples++;
      if (s.tracker.active === 'policy') {
        seen.policySteps++;
        seen.policyMs.push(s.tracker.policyMs);
      }
      seen.maxActorContacts = Math.max(seen.maxActorContacts, s.c);
      seen.minReactorHeadY = Math.min(seen.minReactorHeadY, s.head);
    }
  }
  return seen;
}

function summarize(stats, state, seen) {
  const sim = stats.simTime[1] - stats.simTime[0];
  const p50 = pct(stats.physicsMs, 50);
  return {
    physics_ms_per_control_step: { p50: r(p50), p95: r(pct(stats.physicsMs, 95)), samples: stats.physicsMs.length },
    // What the worker could do: simulated seconds per wall second at the median step cost.
    realtime_factor_capacity: r(1000 / (p50 * state.controlRate), 1),
    ms_per_sim_second: r(p50 * state.controlRate, 1),
    realtime_factor_achieved: r(sim / (stats.wallMs / 1000), 3),
    main_thread_js_ms_per_frame: { p50: r(pct(stats.frameJsMs, 50)), p95: r(pct(stats.frameJsMs, 95)), frames: stats.frameJsMs.length },
    fps: r(1000 / pct(stats.frameIntervalMs, 50), 1),
    max_reactor_actor_contacts: seen.maxActorContacts,
    min_reactor_head_height_m: r(seen.minReactorHeadY),
    resets: state.resetCount,
    // the tracking policy's share of a control step (observation + onnxruntime-web), sampled every 0.5 s
    policy_ms_per_control_step: seen.policyMs.length ? { p50: r(pct(seen.policyMs, 50)), p95: r(pct(seen.policyMs, 95)) } : null,
    policy_share_of_samples: r(seen.policySteps / Math.max(1, seen.samples)),
  };
}

function updateDocs(result) {
  const file = join(ROOT, 'docs/benchmarks.md');
  const start = '<!-- bench:page:start -->', end = '<!-- bench:page:end -->';
  const b = result;
  const section = `${start}
## Browser runtime (page in headless Chromium)

\`npm run bench\` (add \`-- --long\` for the 10-minute heap figure): the built page in headless
Debian Chromium (SwiftShader WebGL, so frames are CPU-rendered and fps is far below a real GPU;
physics runs in its worker on the wall clock regardless; the step cost is sampled once per frame),
measured through \`window.humanx\` over a ${SCENARIO_S} s scenario in which the actor walks into the
reactor and back and plays gestures. Last run ${b.date}, ${b.machine}.

| figure | value |
|---|---|
| physics ms per control step (all substeps + control), p50 / p95 | ${b.physics_ms_per_control_step.p50} / ${b.physics_ms_per_control_step.p95} |
| wall ms per simulated second at p50 (target ≤ 100) | ${b.ms_per_sim_second} |
| real-time factor the worker could sustain (p50) | ${b.realtime_factor_capacity}× |
| real-time factor achieved (sim s / wall s) | ${b.realtime_factor_achieved} |
| main-thread JS ms per frame (rAF callback, excl. GPU), p50 / p95 | ${b.main_thread_js_ms_per_frame.p50} / ${b.main_thread_js_ms_per_frame.p95} |
| frames per second (SwiftShader) | ${b.fps} |
| tracker: samples driven by the policy (else PD + assist) | ${Math.round(100 * b.policy_share_of_samples)} % |
| policy ms per control step (observation + inference, inside the figure above), p50 / p95 | ${b.policy_ms_per_control_step ? `${b.policy_ms_per_control_step.p50} / ${b.policy_ms_per_control_step.p95}` : '—'} |
| most reactor–actor contacts seen / lowest reactor head height / reactor resets | ${b.max_reactor_actor_contacts} / ${b.min_reactor_head_height_m} m / ${b.resets} |
| main-thread JS heap used after 60 s (the worker's heap is separate) | ${b.heap_60s.usedMB} MB |
| main-thread JS heap used after 10 min | ${b.heap_10min ? `${b.heap_10min.usedMB} MB` : 'not run (use --long)'} |
${end}`;
  let text = existsSync(file) ? readFileSync(file, 'utf8') : '# Benchmarks\n';
  if (text.includes(start) && text.includes(end)) text = text.slice(0, text.indexOf(start)) + section + text.slice(text.indexOf(end) + end.length);
  else text = `${text.trimEnd()}\n\n${section}\n`;
  writeFileSync(file, text);
}

build();
const server = await serve();
const browser = await launch();
try {
  const first = await firstReaction(browser, server.url, 'shake my hand');
  const tracker = process.env.HUMANX_TRACKER ? `?tracker=${process.env.HUMANX_TRACKER}` : '';
  const { page, problems, readyError } = await open(browser, server.url + tracker, { width: 960, height: 540 });
  if (readyError) throw new Error(`page did not start: ${readyError}`);
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Performance.enable');
  await page.waitForFunction(() => window.humanx.state().planner.plansMade > 0, null, { timeout: 120_000, polling: 200 });
  await sleep(2000);
  await page.evaluate(() => window.humanx.stats(true) && window.humanx.plannerStats(true));
  const main0 = await mainThread(cdp);
  const seen = await scenario(page, SCENARIO_S);
  const [stats, planStats] = await page.evaluate(() => [window.humanx.stats(true), window.humanx.plannerStats(true)]);
  const main1 = await mainThread(cdp);
  const state = await page.evaluate(() => window.humanx.state());
  const F = await page.evaluate(() => window.humanx.plan()?.reactor.length ?? NaN);
  const result = {
    date: new Date().toISOString().slice(0, 16).replace('T', ' ') + ' UTC',
    machine: `${cpus().length} cores (${cpus()[0]?.model ?? 'unknown CPU'}), ${browser.version()}`,
    ...summarize(stats, state, seen),
    heap_60s: await heap(page, cdp),
    heap_10min: null,
    console_errors: problems.length,
    scenario_s: SCENARIO_S,
    // every main-thread task (frames, the planner's timer, worker messages), not just the frame callback
    main_thread_all_script_ms_per_frame: r((1000 * (main1.script - main0.script)) / stats.frameIntervalMs.length),
    main_thread_busy_share: r((main1.task - main0.task) / (stats.wallMs / 1000), 3),
    planner: summarizePlanner(planStats, { F, fps: state.controlRate, stride: await page.evaluate(() => window.humanx.plannerSettings().stride), backend: state.planner.backend }),
    planner_restarts: state.planner.restarts,
    first,
  };
  if (LONG) {
    await scenario(page, LONG_S - SCENARIO_S);
    result.heap_10min = await heap(page, cdp);
  }
  console.log(JSON.stringify(result, null, 2));
  updateDocs(result);
  updatePlannerDocs(result);
} finally {
  await browser.close();
  server.stop();
}
