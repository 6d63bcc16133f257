// End-to-end: the built page in Debian Chromium, driven only through
// window.humanx and real input events (page.mouse / page.keyboard).
import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { ARTIFACTS, dist, open, state, suite, until } from './harness.mjs';

const VIEW = { width: 960, height: 540 };
const ctx = suite();
const J = { pelvis: 0, head: 15, right_shoulder: 17, left_wrist: 20, right_wrist: 21 };

/** A real left-button drag between two world points on screen. */
async function drag(page, from, to, steps = 12) {
  const a = await page.evaluate((p) => window.humanx.screenPoint(p), from);
  const b = await page.evaluate((p) => window.humanx.screenPoint(p), to);
  for (const [x, y] of [a, b]) {
    const onCanvas = await page.evaluate(([x, y]) => document.elementFromPoint(x, y)?.tagName === 'CANVAS', [x, y]);
    assert.ok(onCanvas, `drag point ${x},${y} is off screen or under an overlay`);
  }
  await page.mouse.move(...a);
  await page.mouse.down();
  for (let i = 1; i <= steps; i++) await page.mouse.move(a[0] + ((b[0] - a[0]) * i) / steps, a[1] + ((b[1] - a[1]) * i) / steps);
  await page.mouse.up();
}

describe('desktop page', () => {
  let page, problems;
  before(async () => {
    ({ page, problems } = await open(ctx.browser, ctx.server.url, VIEW));
  });
  after(() => page?.close());

  test('loads without console errors and physics steps', async () => {
    const s0 = await state(page);
    const s1 = await until(page, (s) => s.simTime > s0.simTime + 1, null, { what: 'sim time to advance 1 s' });
    assert.equal(s1.mode, 'desktop');
    assert.ok(s1.physicsMs > 0, 'physics reports ms per step');
    assert.ok(s1.finite);
    assert.ok(s1.contacts.reactorFloor > 0, 'the reactor stands on the floor');
    assert.equal(s1.reactor.joints.length, 22);
    assert.equal(s1.actor.bodies.length, 24);
    assert.match(await page.textContent('.hud'), /ms \/ step/);
    assert.match(await page.textContent('.help'), /wave/);
    await page.screenshot({ path: join(ARTIFACTS, 'desktop.png') });
    assert.deepEqual(problems, []);
  });

  test('a mouse drag on the floor walks the actor into the reactor, which is pushed', async () => {
    const s0 = await state(page);
    const reactor0 = s0.reactor.joints[J.pelvis];
    // Drag from near the actor's feet to just in front of the reactor.
    await drag(page, [0.3, 0, 0.9], [0, 0, 0.15]);
    const walking = await until(page, (s) => s.walkTarget !== null || s.actor.joints[0][2] < 1.2, null, { what: 'the drag to set a walk target' });
    assert.ok(walking.walkTarget === null || Math.abs(walking.walkTarget[1] - 0.15) < 0.05, `walk target ${walking.walkTarget}`);
    const s1 = await until(page, (s) => s.contacts.reactorActor > 0, null, { timeout: 20_000, what: 'actor-reactor contact' });
    assert.ok(s1.actor.joints[J.pelvis][2] < 0.6, 'the actor walked towards the reactor');
    // The stance foot stays planted while walking: with an idle reference the
    // reactor only moves because the actor touches it.
    const s2 = await until(page, (s) => dist(s.reactor.joints[J.pelvis], reactor0) > 0.03, null, { timeout: 20_000, what: 'the reactor to be displaced' });
    assert.ok(s2.finite);
    await page.screenshot({ path: join(ARTIFACTS, 'contact.png') });
  });

  test('dragging the actor\'s hand moves it by IK', async () => {
    await page.evaluate(() => window.humanx.walkTo(0, 1.5));
    await until(page, (s) => s.walkTarget === null && Math.abs(s.actor.joints[0][2] - 1.5) < 0.1, null, { timeout: 20_000, what: 'the actor to walk back' });
    // and to come to rest: the press goes where the hand was when the state was read (in a fresh-clone CI
    // run the press missed the hand, most likely one still settling from the walk, hit the floor behind
    // it and walked the actor 8.7 m off)
    let s0 = await state(page);
    for (let i = 0; i < 40; i++) {
      // two states a frame or more apart: at CI's 1-2 fps, two reads 250 ms apart often came from the same
      // frame and called a moving hand still
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      await new Promise((r) => setTimeout(r, 250));
      const s = await state(page);
      const still = [J.left_wrist, J.right_wrist].every((j) => dist(s.actor.joints[j], s0.actor.joints[j]) < 0.005);
      s0 = s;
      if (still) break;
    }
    // Grab the hand on the camera's side (the camera starts out on +X), not one behind the body.
    const w = s0.actor.joints[J.left_wrist][0] > s0.actor.joints[J.right_wrist][0] ? J.left_wrist : J.right_wrist;
    const wrist0 = s0.actor.joints[w];
    const goal = [wrist0[0], wrist0[1] + 0.35, wrist0[2] - 0.2];
    await drag(page, wrist0, goal);
    const s1 = await state(page);
    const wrist1 = s1.actor.joints[w];
    assert.ok(dist(wrist1, goal) < dist(wrist0, goal) - 0.15, `wrist ${wrist0} -> ${wrist1}, goal ${goal}`);
    assert.ok(wrist1[1] > wrist0[1] + 0.2, 'the hand was lifted');
    await page.keyboard.press('Escape');
  });

  test('a number key plays a gesture (1 = wave: the right hand goes above the shoulder)', async () => {
    await page.keyboard.press('1');
    const s = await until(page, (x) => x.gesture === 'wave' && x.actor.joints[J.right_wrist][1] > x.actor.joints[J.right_shoulder][1] + 0.15, null, { what: 'the wave' });
    assert.equal(s.actorSource, 'puppet');
  });

  test('the root-assist slider sets the physics setting', async () => {
    const slider = page.locator('input[aria-label="root assist"]');
    await slider.focus();
    for (let i = 0; i < 4; i++) await page.keyboard.press('ArrowLeft');
    const assist = await page.evaluate(() => window.humanx.settings().assist);
    assert.ok(Math.abs(assist - 0.8) < 1e-9, `assist ${assist}`);
    await page.evaluate(() => window.humanx.setSettings({ assist: 1 }));
    assert.equal(await slider.inputValue(), '1');
  });

  test('setPose pins the actor to a given pose until it is driven again', async () => {
    const rest = (await state(page)).actor.joints;
    // T-pose (identity rotations) standing at x = 0.5.
    const root = [0.5, rest[0][1], 1.5];
    await page.evaluate((root) => window.humanx.setPose({ root, rotations: Array.from({ length: 22 }, () => [1, 0, 0, 0]) }), root);
    const s = await until(page, (x) => x.actorSource === 'fixed' && Math.abs(x.actor.joints[0][0] - 0.5) < 1e-9, null, { what: 'the pinned pose' });
    // In the T-pose the wrists are level with the shoulders.
    assert.ok(Math.abs(s.actor.joints[J.right_wrist][1] - s.actor.joints[J.right_shoulder][1]) < 1e-6);
    await page.evaluate(() => window.humanx.walkTo(0, 1.5));
    await until(page, (x) => x.actorSource === 'puppet', null, { what: 'puppeting to resume' });
  });

  test('the prompt is stored for the planner', async () => {
    await page.evaluate(() => window.humanx.setPrompt('shake hands'));
    assert.equal((await state(page)).prompt, 'shake hands');
  });

  test('a crashed physics worker is restarted and the scene resumes', async () => {
    const s0 = await state(page);
    await page.evaluate(() => window.humanx.crashPhysicsWorker('throw'));
    const s1 = await until(page, (s) => s.workerRestarts === s0.workerRestarts + 1, null, { timeout: 5000, what: 'a worker restart' });
    const s2 = await until(page, (s) => s.simTime > s1.simTime + 0.5 && s.finite, null, { timeout: 8000, what: 'sim time to advance after the restart' });
    assert.ok(s2.simTime >= s0.simTime, 'resumed from where it was');
    assert.ok(s2.notices.some((n) => /restart/i.test(n)), `notices: ${s2.notices}`);
  });

  test('a hung physics worker is detected and restarted', async () => {
    const s0 = await state(page);
    await page.evaluate(() => window.humanx.crashPhysicsWorker('hang'));
    const s1 = await until(page, (s) => s.workerRestarts === s0.workerRestarts + 1, null, { timeout: 5000, what: 'a restart after the hang' });
    // the replacement worker loads MuJoCo's WASM again while the planner runs: on 2 busy cores that took more than 8 s
    await until(page, (s) => s.simTime > s1.simTime + 0.5, null, { timeout: 20_000, what: 'sim time after the hang' });
  });

  test('NaN in the simulation resets the reactor and the state stays finite', async () => {
    const s0 = await state(page);
    await page.evaluate(() => window.humanx.injectNaN());
    const s1 = await until(page, (s) => s.resetCount === s0.resetCount + 1, null, { timeout: 5000, what: 'a reactor reset' });
    const s2 = await until(page, (s) => s.simTime > s1.simTime + 0.3, null, { what: 'stepping after the reset' });
    assert.ok(s2.finite);
    assert.ok(s2.reactor.joints[J.head][1] > 1.2, 'the reactor stands again');
    assert.ok(s2.notices.some((n) => /reset/i.test(n)));
    assert.deepEqual(problems, [], 'no console errors across the faults');
    assert.deepEqual(s2.errors, []);
  });
});

describe('emulated headset (IWER)', () => {
  let page, problems;
  before(async () => {
    ({ page, problems } = await open(ctx.browser, `${ctx.server.url}?xr=emulate`, VIEW));
  });
  after(() => page?.close());

  test('an emulated session starts and the headset and controllers drive the actor', async () => {
    await page.evaluate(() => window.humanx.enterXR());
    await until(page, (s) => s.mode === 'emulated-xr' && s.actorSource === 'xr' && s.xrHead, null, { what: 'the XR session' });
    await page.evaluate(() => window.humanx.setHeadPose([0, 1.6, 0]));
    const s0 = await until(page, (s) => Math.abs(s.xrHead.pos[0]) < 1e-3, null, { what: 'the head pose' });
    // One step to the user's left (local −X). The user starts as the actor, facing the
    // reactor (world −Z), and a person facing −Z has their left at world −X.
    await page.evaluate(() => window.humanx.setHeadPose([-0.4, 1.6, 0]));
    // the body follows on the actor clock (30 Hz), a tick after the headset pose is read
    const s1 = await until(page, (s, x0) => Math.abs(s.xrHead.pos[0] - x0) > 0.39 && Math.abs(s.actor.joints[J.head][0] - s.xrHead.pos[0]) < 0.1,
      s0.xrHead.pos[0], { what: 'the head to move' });
    const head0 = s0.actor.joints[J.head], head1 = s1.actor.joints[J.head];
    assert.ok(Math.abs(head1[0] - head0[0] + 0.4) < 0.05, `actor head x ${head0[0]} -> ${head1[0]}`);
    // The pelvis follows over the floor (legs step), the head keeps its height.
    const s2 = await until(page, (s) => Math.abs(s.actor.joints[J.pelvis][0] - head1[0]) < 0.1, null, { what: 'the body to follow the head' });
    assert.ok(Math.abs(s2.actor.joints[J.head][1] - head0[1]) < 0.05);
    // Crouching lowers the pelvis.
    await page.evaluate(() => window.humanx.setHeadPose([-0.4, 1.2, 0]));
    const s3 = await until(page, (s) => s.actor.joints[J.pelvis][1] < s2.actor.joints[J.pelvis][1] - 0.25, null, { what: 'a crouch' });
    // A controller held out in front moves the actor's wrist there.
    await page.evaluate(() => window.humanx.setHeadPose([0, 1.6, 0]));
    await page.evaluate(() => window.humanx.setControllerPose('right', [0.25, 1.3, -0.35]));
    const s4 = await until(page, (s) => s.actor.joints[J.right_wrist][2] < s.actor.joints[J.pelvis][2] - 0.25, null, { what: 'the wrist to follow the controller' });
    assert.ok(s3.finite && s4.finite);
    await page.screenshot({ path: join(ARTIFACTS, 'emulated-xr.png') });
  });

  test('when the XR session ends the page is back in desktop mode', async () => {
    await page.evaluate(() => window.humanx.exitXR());
    const s = await until(page, (x) => x.mode === 'desktop' && x.actorSource === 'puppet', null, { what: 'desktop mode' });
    assert.ok(s.notices.some((n) => /XR session ended/.test(n)));
    const t = s.simTime;
    await until(page, (x) => x.simTime > t + 0.3, null, { what: 'stepping after XR' });
    assert.deepEqual(problems, []);
  });
});

describe('slow motion (?timescale)', () => {
  test('?timescale=0.5 runs physics at half the wall clock; a bad value is named and the page runs in real time', async () => {
    const { page } = await open(ctx.browser, `${ctx.server.url}?timescale=0.5`, VIEW);
    try {
      assert.equal((await page.evaluate(() => window.humanx.settings())).timeScale, 0.5);
      const s0 = await state(page), w0 = Date.now();
      await new Promise((r) => setTimeout(r, 4000));
      const s1 = await state(page), ratio = (s1.simTime - s0.simTime) / ((Date.now() - w0) / 1000);
      // at most half speed (a busy machine may run slower still, never faster)
      assert.ok(ratio > 0.1 && ratio < 0.6, `sim s per wall s ${ratio.toFixed(2)}`);
      assert.ok(s1.notices.some((n) => /0\.5× real time/.test(n)), `notices: ${s1.notices}`);
    } finally {
      await page.close();
    }
    const { page: bad } = await open(ctx.browser, `${ctx.server.url}?timescale=fast`, VIEW);
    try {
      assert.equal((await bad.evaluate(() => window.humanx.settings())).timeScale, 1);
      assert.ok((await state(bad)).notices.some((n) => /\?timescale=fast: want a number in \(0, 1\]/.test(n)));
    } finally {
      await bad.close();
    }
  });
});

describe('broken model files', () => {
  for (const [folder, file, reason] of [
    ['bad-skeleton', 'skeleton.json', /joints must be a list/],
    ['missing', 'humanoid.xml|skeleton.json', /404|not valid/],
  ]) {
    test(`?models=/test-fixtures/${folder}/ shows an error panel naming the file`, async () => {
      const { page, readyError } = await open(ctx.browser, `${ctx.server.url}?models=/test-fixtures/${folder}/`, VIEW);
      try {
        assert.ok(readyError, 'ready rejects');
        const text = await page.textContent('.error-panel', { timeout: 5000 });
        assert.match(text, new RegExp(`/test-fixtures/${folder}/(${file})`));
        assert.match(text, reason);
        const errors = await page.evaluate(() => window.humanx.state === undefined);
        assert.ok(errors, 'the API stays minimal when the page could not start');
        await page.screenshot({ path: join(ARTIFACTS, `error-${folder}.png`) });
      } finally {
        await page.close();
      }
    });
  }
});
