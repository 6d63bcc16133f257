/**
 * The planner worker (workers/planner/worker.ts) bundled by esbuild for a Node
 * worker thread, like node-worker.ts does for physics; onnxruntime-web stays the
 * installed package (its Node build finds its .wasm next to itself).
 */
import { mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { build } from 'esbuild';

const SHIM = `
import { parentPort as __port } from 'node:worker_threads';
globalThis.self = globalThis;
globalThis.postMessage = (m, t) => __port.postMessage(m, t);
globalThis.addEventListener = (type, fn) => { if (type === 'message') __port.on('message', (data) => fn({ data })); };
`;
const REPO = fileURLToPath(new URL('../../', import.meta.url));
let bundled: Promise<string> | null = null;

export function plannerWorkerBundle(root = REPO): Promise<string> {
  bundled ??= (async () => {
    const outfile = join(mkdtempSync(join(tmpdir(), 'humanx-planner-')), 'planner.mjs');
    const ortUrl = pathToFileURL(join(root, 'node_modules/onnxruntime-web/dist/ort.node.min.mjs')).href;
    await build({
      entryPoints: [join(root, 'workers/planner/worker.ts')], bundle: true, format: 'esm', platform: 'node', target: 'node20',
      outfile, logLevel: 'error', banner: { js: SHIM },
      plugins: [{ name: 'ort-external', setup: (b) => {
        b.onResolve({ filter: /^onnxruntime-web$/ }, () => ({ path: ortUrl, external: true }));
        b.onResolve({ filter: /^onnxruntime-web\/webgpu$/ }, (a) => ({ path: a.path, external: true })); // never loaded in Node
      } }],
    });
    return outfile;
  })();
  return bundled;
}
