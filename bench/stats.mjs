// Percentiles and rounding shared by the benchmark scripts.

/** The p-th percentile (p in 0..100) of the samples a, NaN when there are none. */
export const pct = (a, p) => {
  if (!a.length) return NaN;
  const s = [...a].sort((x, y) => x - y);
  return s[Math.min(s.length - 1, Math.floor((p / 100) * s.length))];
};

/** x rounded to d decimals. */
export const r = (x, d = 2) => Math.round(x * 10 ** d) / 10 ** d;
