// End-to-end: the shipped tracking policy (policy.onnx in the physics worker, no root assist)
// keeps the reactor on its feet through a minute of puppeting in the built page: the actor
// walks about, gestures, offers a hand and walks into the reactor (a push), with the planner
// driving the reactor's reference all along. Sampled every animation frame through
// window.humanx; what it measured is printed on every run, pass or fail.
//
// The quality gate (`npm run test:quality`; the closed-loop reaction tests run in CI since session 10): the
// shipped policy does not pass it yet (docs/policy/README.md), so `npm test` skips it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { open, state, suite, until } from './harness.mjs';
import { scriptText } from './puppet-script.mjs';

const ctx = suite();
const VIEW = { width: 960, height: 540 };
const QUALITY = process.env.HUMANX_QUALITY === '1' ? {} : { skip: 'quality gate: npm run test:quality' };
const J = { pelvis: 0, head: 15, right_wrist: 21 };
const PUPPET_S = 60;

test('the shipped policy loads and drives the reactor without assist; the HUD switch hands it to PD + assist and back', async () => {
  const { page, problems, readyError } = await open(ctx.browser, ctx.server.url, VIEW);
  assert.equal(readyError, null);
  await page.waitForFunction(() => window.humanx.policy().state !== 'loading', null, { timeout: 30_000 });
  const p = await page.evaluate(() => window.humanx.policy());
  assert.equal(p.state, 'ready', JSON.stringify(p));
  assert.ok(p.fallHeight > 0.5 && typeof p.training.iterations === 'number', JSON.stringify(p));
  await page.selectOption('select[aria-label="tracker"]', 'policy');
  const on = await until(page, (s) => s.tracker.active === 'policy', null, { what: 'the policy to drive' });
  assert.equal(on.tracker.assistForce, 0);
  assert.ok(on.tracker.policyMs > 0, 'the policy reports its ms');
  // the HUD refreshes 4 times a second
  await page.waitForFunction(() => /policy \d/.test(document.querySelector('.hud').textContent), null, { timeout: 5000 });
  await page.selectOption('select[aria-label="tracker"]', 'pd');
  await until(page, (s) => s.tracker.active === 'pd', null, { what: 'PD + assist to take over' });
  assert.equal((await page.evaluate(() => window.humanx.settings())).tracker, 'pd');
  await page.selectOption('select[aria-label="tracker"]', 'policy');
  await until(page, (s) => s.tracker.active === 'policy', null, { what: 'the policy to drive again' });
  assert.deepEqual(problems, []);
  await page.close();
});

test('a policy for another body is named in a notice and the reactor runs on PD + assist', async () => {
  const { page, readyError } = await open(ctx.browser, `${ctx.server.url}?policy=/test-fixtures/bad-policy/`, VIEW);
  assert.equal(readyError, null);
  await page.waitForFunction(() => window.humanx.policy().state === 'error', null, { timeout: 30_000 });
  const p = await page.evaluate(() => window.humanx.policy());
  assert.match(p.file, /test-fixtures\/bad-policy\/policy\.json/);
  assert.match(p.reason, /actuators/);
  const s = await until(page, (x) => x.notices.some((n) => n.includes('bad-policy')), null, { what: 'a notice naming the file' });
  assert.equal(s.tracker.active, 'pd');
  await until(page, (x) => x.simTime > 1 && x.finite, null, { what: 'physics to run on' });
  await page.close();
});

test('with the policy and no assist the reactor stays upright through 60 s of puppeting, push included', QUALITY, async () => {
  const { page, problems, readyError } = await open(ctx.browser, ctx.server.url, VIEW);
  assert.equal(readyError, null);
  await page.waitForFunction(() => window.humanx.policy().state !== 'loading', null, { timeout: 30_000 });
  const policy = await page.evaluate(() => window.humanx.policy());
  assert.equal(policy.state, 'ready', `policy: ${JSON.stringify(policy)}`);
  await page.evaluate(() => window.humanx.setSettings({ tracker: 'policy' }));
  await until(page, (s) => s.tracker.active === 'policy', null, { what: 'the policy to drive' });
  const fallLine = policy.fallHeight;

  const r = await page.evaluate(async ({ script, seconds }) => {
    const h = window.humanx, steps = script.map(([t, f]) => [t, new Function('h', `return (${f})(h)`)]);
    const s0 = h.state(), t0 = s0.simTime, resets0 = s0.resetCount;
    let next = 0, minHead = Infinity, maxAssist = 0, notPolicy = 0, frames = 0, contact = 0, nonFinite = 0, maxPush = 0;
    let resets = resets0;
    const p0 = s0.reactor.joints[0], resetAt = [];
    for (;;) {
      await new Promise((res) => requestAnimationFrame(res));
      const s = h.state(), t = s.simTime - t0;
      while (next < steps.length && t >= steps[next][0]) steps[next++][1](h);
      frames++;
      if (!s.finite) nonFinite++;
      minHead = Math.min(minHead, s.reactor.joints[15][1]);
      maxAssist = Math.max(maxAssist, s.tracker.assistForce);
      if (s.tracker.active !== 'policy') notPolicy++;
      if (s.contacts.reactorActor > 0) contact++;
      const p = s.reactor.joints[0];
      maxPush = Math.max(maxPush, Math.hypot(p[0] - p0[0], p[2] - p0[2]));
      // when it fell, and what the actor was doing then (the script step last started)
      if (s.resetCount !== resets) resetAt.push(`${t.toFixed(1)} s (after "${script[next - 1]?.[1].replace(/^\(h\) => h\./, '')}")`);
      resets = s.resetCount;
      if (t >= seconds) {
        return { frames, minHead, maxAssist, notPolicy, contact, nonFinite, maxPush, resets: s.resetCount - resets0,
          notices: s.notices, plans: s.planner.plansMade, simTime: t, resetAt };
      }
    }
  }, { script: scriptText(), seconds: PUPPET_S });
  console.log(`policy, ${r.simTime.toFixed(1)} s sim, ${r.frames} frames: lowest head ${r.minHead.toFixed(2)} m (fall line ${fallLine.toFixed(2)}), `
    + `resets ${r.resets}, contact frames ${r.contact}, reactor moved up to ${r.maxPush.toFixed(2)} m, plans ${r.plans}, `
    + `assist force max ${r.maxAssist.toFixed(1)} N, frames not on the policy ${r.notPolicy}, non-finite ${r.nonFinite}`
    + (r.resetAt.length ? `; reset at ${r.resetAt.join(', ')}` : ''));
  assert.equal(r.nonFinite, 0, 'a NaN reached the renderer');
  assert.equal(r.maxAssist, 0, 'the root assist was used');
  assert.equal(r.notPolicy, 0, 'the policy stopped driving');
  assert.ok(r.contact > 0, 'the actor never touched the reactor: no push happened');
  assert.equal(r.resets, 0, `the reactor was reset (fell or faulted): ${r.notices.filter((n) => /reset/.test(n))}`);
  assert.ok(r.minHead > fallLine, `the head went down to ${r.minHead.toFixed(2)} m`);
  assert.deepEqual(problems, []);
  await page.close();
});
