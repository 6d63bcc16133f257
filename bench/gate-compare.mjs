#!/usr/bin/env node
// Two runs of bench/gate-node.mjs over the same seeds, compared seed by seed (a gate run is deterministic given its
// seed, so the pairs differ only in what the two runs changed):
//   node bench/gate-node.mjs --runs 40 > a.log; node bench/gate-node.mjs --runs 40 --free-bones > b.log
//   node bench/gate-compare.mjs a.log b.log    # B − A: mean ± standard error, and in how many seeds fewer / more
import { readFileSync } from 'node:fs';
import { r } from './stats.mjs';

const summary = (file) => {
  const line = readFileSync(file, 'utf8').split('\n').filter((l) => l.startsWith('{')).at(-1);
  if (!line) throw new Error(`${file}: no JSON summary line (did its gate run finish?)`);
  return JSON.parse(line);
};
try {
  const [fa, fb] = process.argv.slice(2);
  if (!fb) throw new Error('usage: node bench/gate-compare.mjs A.log B.log');
  const a = summary(fa), b = summary(fb);
  if (a.seed !== b.seed || a.stand_ups.length !== b.stand_ups.length)
    throw new Error(`${fa} ran seeds ${a.seed}+${a.stand_ups.length}, ${fb} seeds ${b.seed}+${b.stand_ups.length}: not the same seeds`);
  const d = b.stand_ups.map((v, i) => v - a.stand_ups[i]), n = d.length, mean = d.reduce((s, v) => s + v, 0) / n;
  const se = Math.sqrt(d.reduce((s, v) => s + (v - mean) ** 2, 0) / Math.max(1, n - 1) / n);
  console.log(`${n} seeds from ${a.seed}: A ${r(a.mean, 2)}, B ${r(b.mean, 2)} stand-ups a run; B − A ${r(mean, 2)} ± ${r(se, 2)} (s.e.); `
    + `B fewer in ${d.filter((v) => v < 0).length}, more in ${d.filter((v) => v > 0).length}`);
} catch (e) {
  console.error(`gate-compare: ${e.message}`);
  process.exit(1);
}
