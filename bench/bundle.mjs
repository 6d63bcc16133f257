// The Node benchmarks run the page's TypeScript core outside the browser: esbuild bundles an entry
// (re-exports of the modules a benchmark needs) next to node_modules, so its bare imports resolve.
import { mkdirSync, rmSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { build } from 'esbuild';

export const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..');

/** Bundles `entry` (TypeScript source resolved from the repository root) as `name`.mjs and imports it. */
export async function importCore(entry, name) {
  const outdir = join(ROOT, 'node_modules/.cache/humanx-bench');
  mkdirSync(outdir, { recursive: true });
  // one file per process: two benchmarks started together overwrote each other's bundle while it loaded
  const outfile = join(outdir, `${name}-${process.pid}.mjs`);
  process.on('exit', () => rmSync(outfile, { force: true }));
  await build({
    stdin: { contents: entry, resolveDir: ROOT, loader: 'ts' },
    bundle: true, format: 'esm', platform: 'node', target: 'node20', packages: 'external', outfile, logLevel: 'error',
  });
  return import(pathToFileURL(outfile).href);
}
