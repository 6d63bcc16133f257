import { defineConfig } from 'vite';

// Threaded WASM (MuJoCo, onnxruntime-web) needs SharedArrayBuffer, which needs
// cross-origin isolation. Static hosts must send the same two headers (README).
const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

export default defineConfig(({ mode }) => ({
  // No client-side routes: a missing file must answer 404, not index.html.
  appType: 'mpa',
  server: { headers: isolation },
  preview: { headers: isolation },
  worker: { format: 'es' },
  // Both ship their own .wasm next to their JS; pre-bundling would separate them.
  optimizeDeps: { exclude: ['mujoco', 'onnxruntime-web'] },
  // The page runs onnxruntime's plain WASM build (14 MB of WASM); its default build adds WebGPU (JSEP, 28 MB), which
  // the planner imports as 'onnxruntime-web/webgpu' only when the browser offers an adapter. The tests in Node keep
  // the package's Node build.
  resolve: mode === 'test' ? {} : { alias: [{ find: /^onnxruntime-web$/, replacement: 'onnxruntime-web/wasm' }] },
  build: { target: 'es2022' },
  test: {
    include: ['tests/unit/**/*.test.ts', 'tests/integration/**/*.test.ts'],
    environment: 'node',
    testTimeout: 60_000,
  },
}));
