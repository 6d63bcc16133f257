// End-to-end closed loop: the built page in Debian Chromium with the shipped planner
// (onnxruntime-web) driving the simulated reactor (MuJoCo WASM). The actor is an
// emulated person (IWER headset + controller) who walks up and offers a hand, or a
// bundled clip (a repeatable person who waves); prompts and clips are chosen with real
// clicks and key presses; everything is read through window.humanx.
//
// What the quality tests measure (printed on every run, pass or fail):
//  - handshake: the smallest distance between a reactor wrist and the actor's offered
//    (right) wrist within 3 s of the hand being held out;
//  - wave back: the highest reactor wrist above the reactor's head while and after the actor waves;
//  - calm: the largest horizontal pelvis drift in 10 s with no prompt and a still actor.
//
// All three run in CI; the thresholds are the issue's and are not to be loosened to let a weak model through.
// Each gets one retry from a fresh start (twoTries), which a model that does not answer still fails: single
// tries were too often red for a gate. Measured: the handshake passed 30 of 31 (sessions 9–10); in session 12
// a fresh-clone CI run failed "wave back" (the plans never raised a wrist: -0.295 m) and 1 of 3 local runs
// failed "calm" (0.387 m). Session 17 found one cause of first-try failures of "wave back" and "calm" after the
// handshake: a plan asked for before a reset was followed after it; session 18 the other: a reset could leave the
// planner's history as it was before it, a fallen body's included (docs/planner/README.md; both fixed).
// HUMANX_DEBUG=1 prints the handshake's walk-up and reach, and the calm trace, frame by frame.
import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { ARTIFACTS, ROOT, dist, open, sleep, state, suite, until } from './harness.mjs';

const VIEW = { width: 960, height: 540 };
// The closed loop runs small: Chromium's software renderer holds the main thread for hundreds of ms per
// frame at 960×540, and the person the planner sees (the actor clock runs on that thread) moved in jumps.
const LOOP_VIEW = { width: 480, height: 270 };
const J = { pelvis: 0, head: 15, left_wrist: 20, right_wrist: 21 };
/** the emulated person walks up to this distance from the reactor's pelvis (m, headset over the floor) */
const SHAKE_GAP_M = 0.65;
/** and their body must have followed the headset: pelvis to pelvis closer than this when the hand is held out (m) */
const WALKED_UP_M = 0.9;
const HAND_M = 0.25;
const HAND_WITHIN_S = 3;
const DRIFT_M = 0.3;
const CALM_S = 10;
const RECOVER_MS = 2000;
// The quality tests run the page in slow motion (?timescale): on CI's 2 cores Chromium renders in
// software at 1–2 fps and the planner got 4–9 plans in 3.5 s instead of 10, so the tests measured the
// machine's starvation rather than the model. Slowed down, the planner has the wall time a real device
// gives it; the real-time side (plan ms, plan age at use) is `npm run bench`'s. 0.25: at 0.5 a fresh-clone
// CI run still stretched the stride to 25 frames and the calm test came to 0.292 m of its 0.3.
// HUMANX_TIMESCALE=1: real time.
const TIME_SCALE = Number(process.env.HUMANX_TIMESCALE ?? 0.25);
const ctx = suite();
const flat = (a, b) => Math.hypot(a[0] - b[0], a[2] - b[2]);

/** Samples the page every frame for `seconds` of sim time (or until the clip ends + `tail` s). */
function trace(page, { seconds = Infinity, clipTail = null } = {}) {
  return page.evaluate(async ({ seconds, clipTail, J }) => {
    const h = window.humanx, out = [], t0 = h.state().simTime;
    let clipEnd = null;
    for (;;) {
      await new Promise((r) => requestAnimationFrame(r));
      const s = h.state();
      // the followed plan's highest reactor wrist above its head: tells a plan that did not ask from a body that did not follow
      const plan = h.plan();
      const planAbove = plan ? Math.max(...plan.reactor.map((f) => Math.max(f[J.left_wrist][1], f[J.right_wrist][1]) - f[J.head][1])) : null;
      // and its lowest head: tells a plan that crouched from a body that sank under a standing plan
      const planHead = plan ? Math.min(...plan.reactor.map((f) => f[J.head][1])) : null;
      // and how close its wrists come to the actor's right wrist now: tells a plan that did not reach from a body that did not follow
      const aw = s.actor.joints[J.right_wrist];
      const planHand = plan ? Math.min(...plan.reactor.flatMap((f) => [f[J.left_wrist], f[J.right_wrist]].map((w) => Math.hypot(w[0] - aw[0], w[1] - aw[1], w[2] - aw[2])))) : null;
      out.push({ t: s.simTime, r: s.reactor.joints, a: s.actor.joints, resets: s.resetCount, plans: s.planner.plansMade, mode: s.planner.mode, steps: s.planner.steps, stride: s.planner.stride, planAbove, planHead, planHand, planPelvis: plan ? plan.reactor[0][J.pelvis] : null, assist: s.tracker.assistForce, touch: s.contacts.reactorActor, clip: s.clip ? s.clip.time : null, source: s.actorSource });
      if (clipTail !== null && clipEnd === null && (!s.clip || s.clip.done)) clipEnd = s.simTime;
      if (s.simTime - t0 >= seconds || (clipEnd !== null && s.simTime - clipEnd >= clipTail)) return out;
    }
  }, { seconds, clipTail: clipTail ?? null, J });
}

/** A real click on a button of the prompt panel. */
async function click(page, section, label) {
  await page.locator(`.prompt-panel .${section} button`, { hasText: new RegExp(`^${label}$`) }).click();
}

/**
 * Reset the reactor (where it is, or 'home'), take the actor back to the puppet, set a preset by click;
 * the page runs at `timeScale` from here on (the quality tests' slow motion, 1 for the others).
 */
async function fresh(page, preset, where = 'here', timeScale = 1) {
  await page.evaluate(([where, timeScale]) => {
    window.humanx.setSettings({ timeScale });
    window.humanx.stopClip();
    window.humanx.resetReactor(where);
  }, [where, timeScale]);
  if (preset) {
    await click(page, 'presets', preset);
    await until(page, (s, p) => s.promptState.source === 'preset' && s.prompt.toLowerCase() === p.toLowerCase(), preset, { what: `the preset "${preset}"` });
  }
  const s = await state(page);
  await until(page, (x, n) => x.planner.plansMade >= n + 2, s.planner.plansMade, { timeout: 20_000, what: 'plans after the reset' });
}

/**
 * One handshake from a fresh start at home: the emulated person walks up and holds a hand out; returns what
 * the reactor did wrong (empty: it met the hand in time and stood). The scenario's own checks throw.
 */
async function shakeHands(page) {
  await fresh(page, 'Shake my hand', 'home', TIME_SCALE);
  await page.evaluate(() => window.humanx.enterXR());
  await until(page, (s) => s.mode === 'emulated-xr' && s.actorSource === 'xr' && s.xrHead, null, { what: 'the XR session' });
  // the headset's space: it starts at the actor's place, looking at the reactor along −Z
  await page.evaluate(() => window.humanx.setHeadPose([0, 1.6, 0]));
  const s0 = await until(page, (s) => s.xrHead && Math.abs(s.xrHead.pos[1] - 1.6) < 0.01, null, { what: 'the headset at its start' });
  const origin = [s0.xrHead.pos[0], 0, s0.xrHead.pos[2]];
  // the person walks up to the reactor, wherever the prompt has taken it (it may come towards them too),
  // 5 cm per 0.1 s, and stops at the distance people shake hands at (pelvis to pelvis ≈ 0.6–0.7 m in the
  // procedural handshakes; the head is over the pelvis)
  const head = [0, 1.6, 0];
  let toward = [0, -1];
  const walk = [];
  for (let i = 0; i < 40; i++) {
    const sw = await state(page), r = sw.reactor.joints[J.pelvis];
    walk.push(`${(sw.simTime - s0.simTime).toFixed(2)}:${sw.reactor.joints[J.head][1].toFixed(2)}/${r[1].toFixed(2)}/${sw.tracker.assistForce.toFixed(0)}/${sw.contacts.reactorActor}`);
    const dx = r[0] - origin[0] - head[0], dz = r[2] - origin[2] - head[2], gap = Math.hypot(dx, dz);
    toward = [dx / gap, dz / gap];
    if (gap <= SHAKE_GAP_M) break;
    const step = Math.min(0.05, gap - SHAKE_GAP_M);
    head[0] += step * toward[0];
    head[2] += step * toward[1];
    await page.evaluate((p) => window.humanx.setHeadPose(p), head);
    await sleep(100 / TIME_SCALE);
  }
  // and hold the right controller out towards the reactor at handshake height, 0.35 m in front of the head
  const hand = [head[0] + 0.35 * toward[0] - 0.05 * toward[1], 1.0, head[2] + 0.35 * toward[1] + 0.05 * toward[0]];
  const t0 = await page.evaluate((hand) => {
    window.humanx.setControllerPose('right', hand);
    return window.humanx.state().simTime;
  }, hand);
  const tr = await trace(page, { seconds: HAND_WITHIN_S + 0.5 });
  await page.evaluate(() => window.humanx.exitXR());
  const offered = tr.filter((f) => f.t >= t0 && f.t <= t0 + HAND_WITHIN_S);
  // the closer reactor wrist to the actor's offered (right) wrist
  const hands = (f) => Math.min(dist(f.r[J.left_wrist], f.a[J.right_wrist]), dist(f.r[J.right_wrist], f.a[J.right_wrist]));
  let best = Infinity, at = null;
  for (const f of offered) {
    const d = hands(f);
    if (d < best) [best, at] = [d, f.t - t0];
  }
  const last = offered.at(-1);
  const start = hands(offered[0]);
  const minHead = Math.min(...tr.map((f) => f.r[J.head][1]));
  const planHead = Math.min(...tr.map((f) => f.planHead ?? Infinity));
  const planHand = Math.min(...offered.map((f) => f.planHand ?? Infinity));
  if (process.env.HUMANX_DEBUG) console.log(`walk-up (s: head/pelvis/assist N/contacts): ${walk.join(' ')}`);
  if (process.env.HUMANX_DEBUG) console.log(`reach (s: head/pelvis/assist N/contacts/hands/plan's hands/pelvis gap/plans): ${tr.map((f) => `${(f.t - t0).toFixed(2)}:${f.r[J.head][1].toFixed(2)}/${f.r[J.pelvis][1].toFixed(2)}/${f.assist.toFixed(0)}/${f.touch}/${hands(f).toFixed(2)}/${f.planHand?.toFixed(2)}/${flat(f.a[J.pelvis], f.r[J.pelvis]).toFixed(2)}/${f.plans}`).join(' ')}`);
  console.log(`handshake: actor pelvis ${s0.actor.joints[J.pelvis].map((v) => v.toFixed(2))} → ${last.a[J.pelvis].map((v) => v.toFixed(2))}, reactor pelvis ${s0.reactor.joints[J.pelvis].map((v) => v.toFixed(2))} → ${last.r[J.pelvis].map((v) => v.toFixed(2))}`);
  console.log(`handshake: closest reactor wrist to the offered hand ${best.toFixed(3)} m at +${at?.toFixed(2)} s (in the plans ${planHand.toFixed(3)} m; ${start.toFixed(3)} m when offered; pelvis distance then ${flat(last.a[0], last.r[0]).toFixed(2)} m, offered hand ${last.a[J.right_wrist].map((v) => v.toFixed(2))}); lowest reactor head ${minHead.toFixed(2)} m (in the plans ${planHead.toFixed(2)} m; standing ${s0.reactor.joints[J.head][1].toFixed(2)}); plans ${tr.at(-1).plans - tr[0].plans}, modes ${[...new Set(tr.map((f) => f.mode))]}; notices ${(await state(page)).notices.slice(-3)}`);
  await page.screenshot({ path: join(ARTIFACTS, 'closed-loop-handshake.png') });
  assert.ok(flat(offered[0].a[J.pelvis], offered[0].r[J.pelvis]) < WALKED_UP_M, `the emulated person's body did not walk up with the headset (pelvis to pelvis ${flat(offered[0].a[J.pelvis], offered[0].r[J.pelvis]).toFixed(2)} m)`);
  assert.ok(last.a[J.right_wrist][1] > last.a[J.pelvis][1], 'the offered hand is held out above the pelvis');
  const failures = [];
  if (tr.at(-1).resets !== s0.resetCount) failures.push('the reactor fell or was reset');
  if (!(minHead > 0.8 * s0.reactor.joints[J.head][1])) failures.push(`the reactor did not stay standing (head down to ${minHead.toFixed(2)} m)`);
  if (!(best < HAND_M)) failures.push(`closest hands ${best.toFixed(3)} m, want < ${HAND_M} m within ${HAND_WITHIN_S} s`);
  return failures;
}

/**
 * The actor (a bundled clip) waves with "Wave back" set; returns what the reactor did wrong (empty: a wrist
 * rose above its head and it stood).
 */
async function waveBack(page) {
  await fresh(page, 'Wave back', 'here', TIME_SCALE);
  const s0 = await state(page);
  await click(page, 'clips', 'wave');
  await until(page, (s) => s.actorSource === 'clip', null, { what: 'the clip to play' });
  const tr = await trace(page, { clipTail: 2 });
  const above = Math.max(...tr.map((f) => Math.max(f.r[J.left_wrist][1], f.r[J.right_wrist][1]) - f.r[J.head][1]));
  const actorAbove = Math.max(...tr.map((f) => Math.max(f.a[J.left_wrist][1], f.a[J.right_wrist][1]) - f.a[J.head][1]));
  const planAbove = Math.max(...tr.map((f) => f.planAbove ?? -Infinity));
  console.log(`wave back: highest reactor wrist ${above >= 0 ? 'above' : 'below'} its head by ${Math.abs(above).toFixed(3)} m (in the plans: ${planAbove.toFixed(3)} m; the actor's: ${actorAbove.toFixed(3)} m); plans ${tr.at(-1).plans - tr[0].plans}`);
  await page.screenshot({ path: join(ARTIFACTS, 'closed-loop-wave.png') });
  // The clip's wave (wrists above the head for 1.8 s of its 4.7) is what the reactor answers: a trace that did not
  // see it (seen once in CI: the actor's wrists 0.683 m below its head throughout, 21 plans) tested nothing,
  // so it says what the actor did instead and counts as a failed try.
  const played = tr.filter((f) => f.clip !== null).map((f) => f.clip);
  const gaps = played.slice(1).map((t, i) => t - played[i]);
  const failures = [];
  if (!(actorAbove > 0)) {
    failures.push(`the actor clip did not wave above its head (its wrists ${(-actorAbove).toFixed(3)} m below it; clip time seen ${played.length ? `${played[0].toFixed(2)}–${played.at(-1).toFixed(2)} s, largest step ${Math.max(0, ...gaps).toFixed(2)} s` : 'never'}; actor sources ${[...new Set(tr.map((f) => f.source))]})`);
    return failures;
  }
  if (tr.at(-1).resets !== s0.resetCount) failures.push('the reactor fell or was reset');
  if (!(above > 0)) failures.push(`the reactor's wrists stayed ${(-above).toFixed(3)} m below its head`);
  return failures;
}

/**
 * No prompt, the actor standing still 1.5 m in front of the reactor at home, 10 s; returns what the reactor
 * did wrong (empty: its pelvis stayed within 0.3 m of where it started).
 */
async function stayCalm(page) {
  await page.fill('.prompt-panel input', '');
  await page.press('.prompt-panel input', 'Enter');
  await until(page, (s) => s.promptState.source === 'none' && s.prompt === '', null, { what: 'the prompt to clear' });
  // the actor back at the start facing the reactor: the last hop is towards it (a hop longer than 0.3 m
  // turns the puppet the way it walks; walking back from the handshake alone left its back to the reactor)
  for (const z of [1.9, 1.5]) {
    await page.evaluate((z) => window.humanx.walkTo(0, z), z);
    await until(page, (s) => s.walkTarget === null && s.actorSource === 'puppet', null, { timeout: 20_000, what: 'the actor to stand still' });
  }
  // where the page starts: facing the actor 1.5 m away (after the other tests it may stand anywhere)
  await fresh(page, null, 'home', TIME_SCALE);
  const tr = await trace(page, { seconds: CALM_S });
  const p0 = tr[0].r[J.pelvis];
  const drift = Math.max(...tr.map((f) => flat(f.r[J.pelvis], p0)));
  const actorMoved = Math.max(...tr.map((f) => dist(f.a[J.pelvis], tr[0].a[J.pelvis])));
  const plans = tr.at(-1).plans - tr[0].plans;
  const minHead = Math.min(...tr.map((f) => f.r[J.head][1]));
  // the followed plans' own drift and lowest head: tell a plan that walked or crouched from a body that slid or sank
  const planDrift = Math.max(...tr.map((f) => (f.planPelvis ? flat(f.planPelvis, p0) : 0)));
  const planHead = Math.min(...tr.map((f) => f.planHead ?? Infinity));
  const used = [...new Set(tr.map((f) => `${f.steps}/${f.stride}`))];
  if (process.env.HUMANX_DEBUG) console.log(`calm (s: head/plan's head/drift/plan's drift/assist N/contacts): ${tr.map((f) => `${(f.t - tr[0].t).toFixed(2)}:${f.r[J.head][1].toFixed(2)}/${f.planHead?.toFixed(2)}/${flat(f.r[J.pelvis], p0).toFixed(2)}/${f.planPelvis ? flat(f.planPelvis, p0).toFixed(2) : '-'}/${f.assist.toFixed(0)}/${f.touch}`).join(' ')}`);
  console.log(`calm: largest pelvis drift ${drift.toFixed(3)} m in ${(tr.at(-1).t - tr[0].t).toFixed(1)} s over ${plans} plans (in the plans ${planDrift.toFixed(3)} m; DDIM steps/stride used: ${used}); lowest head ${minHead.toFixed(2)} m (in the plans ${planHead.toFixed(2)} m); resets ${tr.at(-1).resets - tr[0].resets}`);
  assert.ok(actorMoved < 0.02, `the actor moved ${actorMoved} m`);
  assert.ok(flat(tr[0].r[J.pelvis], [0, 0, 0]) < 0.1 && flat(tr[0].a[J.pelvis], tr[0].r[J.pelvis]) > 1.4, 'the reactor stands at home, facing the actor 1.5 m away');
  assert.ok(plans >= 10, `only ${plans} plans in ${CALM_S} s: the planner was not driving the reactor`);
  const failures = [];
  if (!(drift <= DRIFT_M)) failures.push(`the reactor drifted ${drift.toFixed(3)} m`);
  return failures;
}

/**
 * The loop is stochastic (sampled plans, timed by a loaded 2-core machine): a behaviour that fails gets one
 * more try from a fresh start, and the test sees the second try's failures.
 */
async function twoTries(name, scenario) {
  const first = await scenario();
  if (!first.length) return first;
  console.log(`${name}, attempt 1 of 2 failed: ${first.join('; ')}`);
  return scenario();
}

describe('closed loop: the planner drives the reactor', () => {
  let page, problems;
  before(async () => {
    // HUMANX_TRACKER=pd|policy: the quality gate on one tracker (default: the page's own default)
    const tracker = process.env.HUMANX_TRACKER ? `&tracker=${process.env.HUMANX_TRACKER}` : '';
    ({ page, problems } = await open(ctx.browser, `${ctx.server.url}?xr=emulate&devui=0${tracker}`, LOOP_VIEW));
    await until(page, (s) => s.planner.plansMade > 0, null, { timeout: 90_000, what: 'the first plan' });
  });
  after(() => page?.close());

  test('plans flow, the HUD shows the planner and presets did not load the text encoder', async () => {
    const s = await until(page, (x) => x.planner.plansMade >= 3, null, { timeout: 20_000, what: '3 plans' });
    assert.ok(['full', 'degraded'].includes(s.planner.mode), `mode ${s.planner.mode}`);
    assert.ok(s.planner.lastMs.total > 0 && s.planner.planAge !== null);
    // the HUD refreshes on frames, a few per second here
    await page.waitForFunction(() => [...document.querySelectorAll('.hud [data-slot^="planner:"]')].every((e) => e.textContent !== '—'), null, { timeout: 10_000 });
    assert.match(await page.textContent('.hud [data-slot="planner:mode"]'), /full|degraded/);
    const plan = await page.evaluate(() => window.humanx.plan());
    assert.equal(plan.reactor.length, 40);
    assert.equal(plan.actor[0].length, 22);
    await click(page, 'presets', 'Wave back');
    await until(page, (x) => x.promptState.source === 'preset', null, { what: 'a preset prompt' });
    assert.equal((await state(page)).promptState.encoderLoaded, false, 'a preset must not start the text encoder');
    assert.deepEqual(problems, []);
  });

  test('"shake my hand": an emulated person (IWER headset) walks up and offers a hand; the reactor\'s hand meets it within 3 s and it stays standing', async () => {
    assert.deepEqual(await twoTries('handshake', () => shakeHands(page)), []);
  });

  test('"wave back": while the actor waves, the reactor\'s wrist rises above its head', async () => {
    assert.deepEqual(await twoTries('wave back', () => waveBack(page)), []);
  });

  test('no prompt and a still actor: the reactor stays calm (no drift beyond 0.3 m in 10 s)', async () => {
    assert.deepEqual(await twoTries('calm', () => stayCalm(page)), []);
  });

  test('the planner worker killed mid-run: the reactor falls back to standing with a notice and plans again within 2 s', async () => {
    await fresh(page, null);
    // the page in steady state: the standby worker loads the model in the background after the first start
    const s0 = await until(page, (s) => ['full', 'degraded'].includes(s.planner.mode) && s.planner.standbyReady, null,
      { timeout: 30_000, what: 'a running planner with its standby loaded' });
    const ms = await page.evaluate(async () => {
      const h = window.humanx, r0 = h.state().planner.restarts, t0 = performance.now();
      h.crashPlannerWorker('kill');
      for (;;) {
        await new Promise((r) => setTimeout(r, 10));
        const p = h.state().planner;
        if (p.restarts > r0 && p.plansMade > 0 && p.planAge !== null && p.mode !== 'fallback') return performance.now() - t0;
        if (performance.now() - t0 > 20_000) return Infinity;
      }
    });
    const s1 = await state(page);
    console.log(`planner kill → following a new plan after ${Math.round(ms)} ms`);
    assert.ok(s1.notices.some((n) => /Planner failed/.test(n)), `notices: ${s1.notices}`);
    assert.equal(s1.planner.restarts, s0.planner.restarts + 1);
    assert.ok(s1.reactor.joints[J.head][1] > 1.0, 'the reactor stands');
    assert.ok(ms <= RECOVER_MS, `recovered after ${Math.round(ms)} ms`);
  });

  test('a motion file dropped onto the page plays as the actor; a broken one is named in a notice', async () => {
    const drop = async (name, text) => {
      const dt = await page.evaluateHandle(([name, text]) => {
        const d = new DataTransfer();
        d.items.add(new File([text], name, { type: 'application/json' }));
        return d;
      }, [name, text]);
      await page.dispatchEvent('body', 'dragover', { dataTransfer: dt });
      await page.dispatchEvent('body', 'drop', { dataTransfer: dt });
    };
    await drop('my-take.json', readFileSync(join(ROOT, 'public/clips/talk.json'), 'utf8'));
    const s = await until(page, (x) => x.clip?.name === 'my-take.json', null, { what: 'the dropped clip to play' });
    assert.equal(s.actorSource, 'clip');
    assert.equal(s.clip.kind, 'talk');
    await drop('broken.json', '{"fps": 30, "positions": [[1, 2, 3]]}');
    const s2 = await until(page, (x) => x.notices.some((n) => n.startsWith('broken.json:')), null, { what: 'a notice naming the broken file' });
    assert.match(s2.notices.find((n) => n.startsWith('broken.json:')), /positions must be a list of at least 2 frames/);
    assert.equal(s2.clip?.name, 'my-take.json', 'the broken file did not replace the playing clip');
    await page.evaluate(() => window.humanx.stopClip());
  });

  test('free text is encoded by the text encoder, loaded on first use', async () => {
    assert.equal((await state(page)).promptState.encoderLoaded, false);
    await page.fill('.prompt-panel input', 'please come and shake my hand');
    await page.press('.prompt-panel input', 'Enter');
    const s = await until(page, (x) => x.promptState.source === 'encoder' || x.promptState.error, null, { timeout: 90_000, what: 'the free-text embedding' });
    assert.equal(s.promptState.error, null);
    assert.equal(s.promptState.encoderLoaded, true);
    assert.equal(s.prompt, 'please come and shake my hand');
    const n = s.planner.plansMade;
    const s2 = await until(page, (x) => x.planner.plansMade > n + 1, null, { timeout: 20_000, what: 'plans with the free-text prompt' });
    assert.equal((await page.evaluate(() => window.humanx.plan())).prompted, true);
    assert.deepEqual(s2.errors, []);
    assert.deepEqual(problems, []);
  });
});

describe('broken planner files: the page runs on with the standing reactor', () => {
  for (const [folder, file, reason] of [
    ['bad-planner', 'planner.json', /features must be an object/],
    ['missing', 'planner.json|planner.onnx', /404/],
  ]) {
    test(`?planner=/test-fixtures/${folder}/ shows an error panel naming the file`, async () => {
      const { page, readyError } = await open(ctx.browser, `${ctx.server.url}?planner=/test-fixtures/${folder}/`, VIEW);
      try {
        assert.equal(readyError, null, 'the page starts without the planner');
        const text = await page.textContent('.error-panel', { timeout: 10_000 });
        assert.match(text, new RegExp(`/test-fixtures/${folder}/(${file})`));
        assert.match(text, reason);
        const s0 = await until(page, (s) => s.planner.mode === 'unavailable', null, { what: 'the planner to be unavailable' });
        const s1 = await until(page, (s, t) => s.simTime > t + 1, s0.simTime, { what: 'physics to keep stepping' });
        assert.ok(s1.reactor.joints[J.head][1] > 1.2, 'the reactor stands');
        assert.ok(s1.errors.some((e) => e.includes(`/test-fixtures/${folder}/`)), `errors: ${s1.errors}`);
        await page.screenshot({ path: join(ARTIFACTS, `planner-error-${folder}.png`) });
        await page.click('.error-panel button');
        assert.equal(await page.locator('.error-panel').count(), 0, 'the panel can be dismissed');
      } finally {
        await page.close();
      }
    });
  }
});
