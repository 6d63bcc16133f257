// Shared by the e2e suite and the benchmark: builds the page (vite build), serves
// it with `vite preview` (COOP/COEP headers from vite.config.ts) on a free port,
// and drives Debian's Chromium through playwright-core.
import { spawn, spawnSync } from 'node:child_process';
import { mkdirSync } from 'node:fs';
import { createServer } from 'node:net';
import { join } from 'node:path';
import { after, before } from 'node:test';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

export const ROOT = fileURLToPath(new URL('../..', import.meta.url));
/** screenshots kept as test artifacts */
export const ARTIFACTS = join(ROOT, 'test-results');
const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
const FLAGS = [
  '--no-sandbox', '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--no-first-run', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
  // Headless tabs are never "hidden", but keep timers and rAF at full rate regardless.
  '--disable-background-timer-throttling', '--disable-renderer-backgrounding', '--disable-backgrounding-occluded-windows',
  '--enable-precise-memory-info',
];

const freePort = () =>
  new Promise((resolve, reject) => {
    const s = createServer();
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
    s.on('error', reject);
  });

/** Builds dist/ unless HUMANX_SKIP_BUILD=1 (set it when dist/ is fresh). */
export function build() {
  if (process.env.HUMANX_SKIP_BUILD === '1') return;
  const r = spawnSync('npx', ['vite', 'build', '--logLevel', 'error'], { cwd: ROOT, stdio: 'inherit' });
  if (r.status !== 0) throw new Error(`vite build failed (exit ${r.status})`);
}

/** Starts `vite preview` on a free port; resolves { url, stop }. */
export async function serve() {
  const port = await freePort();
  const proc = spawn('npx', ['vite', 'preview', '--port', String(port), '--strictPort', '--host', '127.0.0.1'], {
    cwd: ROOT, stdio: ['ignore', 'pipe', 'pipe'], detached: true,
  });
  let log = '';
  proc.stdout.on('data', (d) => (log += d));
  proc.stderr.on('data', (d) => (log += d));
  const url = `http://127.0.0.1:${port}/`;
  for (let i = 0; ; i++) {
    try {
      if ((await fetch(url)).ok) break;
    } catch {}
    if (i > 150 || proc.exitCode !== null) throw new Error(`vite preview did not start:\n${log}`);
    await new Promise((r) => setTimeout(r, 100));
  }
  const stop = () => {
    try {
      process.kill(-proc.pid, 'SIGTERM');
    } catch {}
  };
  return { url, stop };
}

export async function launch() {
  return chromium.launch({ executablePath: CHROMIUM, args: FLAGS, headless: true });
}

/**
 * Emscripten's runtime (MuJoCo WASM) logs these three lines with console.error when a module is still
 * instantiating after 10 s: a progress note, not a fault (a fresh-clone CI run restarting the physics worker
 * on its loaded 2 cores printed them; the worker then ran).
 */
const EMSCRIPTEN_SLOW_START = /^(still waiting on run dependencies:|dependency: wasm-instantiate|\(end of list\))$/;

/**
 * Opens the page and collects console errors and page errors into `problems`.
 * Resolves once window.humanx.ready settled (rejections are returned, not thrown).
 */
export async function open(browser, url, { width = 1280, height = 720 } = {}) {
  const page = await browser.newPage({ viewport: { width, height } });
  const problems = [];
  page.on('console', (m) => m.type() === 'error' && !EMSCRIPTEN_SLOW_START.test(m.text()) && problems.push(`console: ${m.text()}`));
  page.on('pageerror', (e) => problems.push(`pageerror: ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => !!(window.humanx && window.humanx.ready), null, { timeout: 30_000 });
  const readyError = await page.evaluate(() => window.humanx.ready.then(() => null, (e) => String(e?.message ?? e)));
  return { page, problems, readyError };
}

/** Polls fn(state) in the page until truthy; returns the state. */
export async function until(page, predicate, arg, { timeout = 15_000, what = 'condition' } = {}) {
  const t0 = Date.now();
  for (;;) {
    const s = await page.evaluate(() => window.humanx.state());
    if (predicate(s, arg)) return s;
    if (Date.now() - t0 > timeout) throw new Error(`timed out after ${timeout} ms waiting for ${what}; last state: ${JSON.stringify(summary(s))}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

export const summary = (s) => ({
  mode: s.mode, simTime: s.simTime, resetCount: s.resetCount, workerRestarts: s.workerRestarts, finite: s.finite,
  contacts: s.contacts, errors: s.errors, notices: s.notices, actorPelvis: s.actor.joints[0], reactorPelvis: s.reactor.joints[0],
});

/** One built page, server and browser for a test file: `ctx.server` and `ctx.browser` are set in `before`. */
export function suite() {
  const ctx = { server: null, browser: null };
  before(async () => {
    mkdirSync(ARTIFACTS, { recursive: true });
    build();
    ctx.server = await serve();
    ctx.browser = await launch();
  });
  after(async () => {
    await ctx.browser?.close();
    ctx.server?.stop();
  });
  return ctx;
}

export const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
export const state = (page) => page.evaluate(() => window.humanx.state());
export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
