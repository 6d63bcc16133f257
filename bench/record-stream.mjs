// Records what the page's physics worker is told to track: every `reference` and `actor-plan`
// message the main thread posts (plans after IK and blending), with a trace of the simulated
// reactor, while the reactor (a still actor, no prompt or --prompt's; --puppet: the actor plays the policy quality
// gate's minute of puppeting, tests/e2e/puppet-script.mjs) is driven by the chosen tracker.
// The JSON replays offline: `python scripts/replay-stream.py FILE` runs a policy or the balance
// teacher on it in Python MuJoCo, so a page failure can be reproduced without a browser.
//
//   node bench/record-stream.mjs [--tracker policy|pd] [--seconds 6] [--prompt TEXT] [--timescale 1] [--puppet] [--out stream.json]
import { writeFileSync } from 'node:fs';
import { parseArgs } from 'node:util';
import { launch, open, serve, until } from '../tests/e2e/harness.mjs';
import { scriptText } from '../tests/e2e/puppet-script.mjs';

const { values: arg } = parseArgs({
  options: {
    tracker: { type: 'string', default: 'policy' }, seconds: { type: 'string', default: '6' }, out: { type: 'string', default: 'stream.json' },
    prompt: { type: 'string', default: '' }, timescale: { type: 'string', default: '1' }, puppet: { type: 'boolean', default: false },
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
  await page.evaluate(() => {
    const log = (window.__stream = []);
    const post = Worker.prototype.postMessage;
    Worker.prototype.postMessage = function (msg, ...rest) {
      if (msg && (msg.type === 'reference' || msg.type === 'actor-plan')) {
        const data = msg.frames ?? msg.joints;
        // at: the physics' sim time the page had last seen when it posted (a replay posts it then)
        if (data.length) log.push({ type: msg.type, t0: msg.t0, replace: msg.replace, at: window.humanx.state().simTime, data: Array.from(data) });
      }
      return post.call(this, msg, ...rest);
    };
    window.humanx.stopClip();
    window.humanx.resetReactor('home');
  });
  const trace = await page.evaluate(async ({ seconds, script }) => {
    const h = window.humanx, out = [], t0 = h.state().simTime;
    const steps = script.map(([t, f]) => [t, new Function('h', `return (${f})(h)`)]);
    for (let next = 0; ;) {
      await new Promise((r) => setTimeout(r, 50));
      const s = h.state();
      while (next < steps.length && s.simTime - t0 >= steps[next][0]) steps[next++][1](h);
      out.push({ t: s.simTime, reactor: s.reactor.joints, actor: s.actor.joints, resets: s.resetCount });
      if (s.simTime - t0 > seconds) return out;
    }
  }, { seconds: Number(arg.seconds), script: arg.puppet ? scriptText() : [] });
  const messages = await page.evaluate(() => window.__stream);
  const skeleton = await (await fetch(`${server.url}/models/skeleton.json`)).json();
  writeFileSync(arg.out, JSON.stringify({ tracker: arg.tracker, dofs: skeleton.joints.flatMap((j) => j.dofs ?? []), messages, trace }));
  const fell = trace[trace.length - 1].resets - trace[0].resets;
  console.log(`wrote ${arg.out}: ${messages.length} messages, ${trace.length} trace samples over ${arg.seconds} s, ${fell} resets (${arg.tracker})`);
} finally {
  await browser.close();
  server.stop();
}
