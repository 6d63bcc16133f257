// Records what the page's physics worker is told to track: every `reference` and `actor-plan`
// message the main thread posts (plans after IK and blending), with a trace of the simulated
// reactor, while the reactor (a still actor, no prompt or --prompt's; --puppet: the actor plays the policy quality
// gate's minute of puppeting, tests/e2e/puppet-script.mjs) is driven by the chosen tracker.
// The JSON replays offline: `python scripts/replay-stream.py FILE` runs a policy or the balance
// teacher on it in Python MuJoCo, so a page failure can be reproduced without a browser.
//
// --plans also records what the planner was asked and answered: each request's history (H × 2 × J × 3, Y-up) and
// each followed plan's reactor frames, for `python scripts/plans-offline.py FILE` (the same histories handed to
// the offline planner: what the page's loop adds to the planner's own plans).
//
//   node bench/record-stream.mjs [--tracker policy|pd] [--seconds 6] [--prompt TEXT] [--timescale 1] [--puppet] [--plans] [--out stream.json]
import { writeFileSync } from 'node:fs';
import { parseArgs } from 'node:util';
import { launch, open, serve, until } from '../tests/e2e/harness.mjs';
import { scriptText } from '../tests/e2e/puppet-script.mjs';

const { values: arg } = parseArgs({
  options: {
    tracker: { type: 'string', default: 'policy' }, seconds: { type: 'string', default: '6' }, out: { type: 'string', default: 'stream.json' },
    prompt: { type: 'string', default: '' }, timescale: { type: 'string', default: '1' }, puppet: { type: 'boolean', default: false },
    plans: { type: 'boolean', default: false },
  },
});
const server = await serve();
const browser = await launch();
try {
  const { page, readyError } = await open(browser, `${server.url}?devui=0&tracker=${arg.tracker}`, { width: 480, height: 270 });
  if (readyError) throw new Error(`page not ready: ${readyError}`);
  await until(page, (s) => s.planner.plansMade > 0, null, { timeout: 90_000, what: 'the first plan' });
  await page.evaluate((timeScale) => window.humanx.setSettings({ timeScale }), Number(arg.timescale));
  await page.fill('.prompt-panel input', arg.prompt);
  await page.press('.prompt-panel input', 'Enter');
  // Wrap Worker.postMessage from here on (frames are copied: the posted buffers are transferred).
  await page.evaluate((plans) => {
    const log = (window.__stream = []), asked = (window.__asked = []);
    const post = Worker.prototype.postMessage;
    Worker.prototype.postMessage = function (msg, ...rest) {
      if (plans && msg?.type === 'plan') asked.push({ id: msg.id, at: window.humanx.state().simTime, history: Array.from(msg.history) });
      if (msg && (msg.type === 'reference' || msg.type === 'actor-plan')) {
        const data = msg.frames ?? msg.joints;
        // at: the physics' sim time the page had last seen when it posted (a replay posts it then)
        if (data.length) log.push({ type: msg.type, t0: msg.t0, replace: msg.replace, at: window.humanx.state().simTime, data: Array.from(data) });
      }
      return post.call(this, msg, ...rest);
    };
    window.humanx.stopClip();
    window.humanx.resetReactor('home');
  }, arg.plans);
  const { trace, followed } = await page.evaluate(async ({ seconds, script, plans }) => {
    const h = window.humanx, out = [], followed = [], t0 = h.state().simTime;
    const steps = script.map(([t, f]) => [t, new Function('h', `return (${f})(h)`)]);
    for (let next = 0; ;) {
      await new Promise((r) => setTimeout(r, 50));
      const s = h.state(), p = plans ? h.plan() : null;
      while (next < steps.length && s.simTime - t0 >= steps[next][0]) steps[next++][1](h);
      out.push({ t: s.simTime, reactor: s.reactor.joints, actor: s.actor.joints, resets: s.resetCount });
      if (p && p.id !== followed.at(-1)?.id) followed.push({ id: p.id, histEnd: p.histEnd, reactor: p.reactor });
      if (s.simTime - t0 > seconds) return { trace: out, followed };
    }
  }, { seconds: Number(arg.seconds), script: arg.puppet ? scriptText() : [], plans: arg.plans });
  const messages = await page.evaluate(() => window.__stream);
  const plans = arg.plans ? { asked: await page.evaluate(() => window.__asked), followed } : undefined;
  const skeleton = await (await fetch(`${server.url}/models/skeleton.json`)).json();
  writeFileSync(arg.out, JSON.stringify({ tracker: arg.tracker, prompt: arg.prompt, dofs: skeleton.joints.flatMap((j) => j.dofs ?? []), messages, trace, plans }));
  const fell = trace[trace.length - 1].resets - trace[0].resets;
  console.log(`wrote ${arg.out}: ${messages.length} messages, ${trace.length} trace samples over ${arg.seconds} s, ${fell} resets (${arg.tracker})`
    + (plans ? `, ${plans.asked.length} plan requests and ${plans.followed.length} followed plans` : ''));
} finally {
  await browser.close();
  server.stop();
}
