#!/bin/bash
# The policy's quality gate (60 s of puppeting, tests/e2e/policy.test.mjs) run in interleaved pairs over built
# pages that differ in one thing, e.g. models/policy.json: one gate run is chaotic (sd ≈ 2 stand-ups), and runs far
# apart differ by more than most changes do, so only alternating runs on an idle machine compare.
#   npm run build && cp -r dist /tmp/a && cp -r dist /tmp/b && (edit /tmp/b/models/policy.json)
#   bash bench/gate-pairs.sh 10 /tmp/a /tmp/b      # prints, per run: the stand-ups and when they came
# Each run copies its page into dist/ (overwritten) and runs the gate on it.
set -u
cd "$(dirname "$0")/.." || exit 1
N=$1; shift
for i in $(seq "$N"); do for d in "$@"; do
  rm -rf dist && cp -r "$d" dist
  out=$(HUMANX_SKIP_BUILD=1 HUMANX_QUALITY=1 timeout 400 node --test --test-concurrency=1 --test-name-pattern='60 s of puppeting' tests/e2e/policy.test.mjs 2>&1)
  line=$(echo "$out" | grep -o 'policy, [0-9.]* s sim.*' | head -1)
  [ -n "$line" ] || { echo "$(basename "$d") run $i: no result"; continue; }
  echo "$(basename "$d") run $i: stand-ups $(echo "$line" | grep -o 'resets [0-9]*' | cut -d' ' -f2)," \
       "at $(echo "$line" | grep -o 'reset at .*' | grep -o '[0-9.]* s (' | tr -d '(' | tr '\n' ' ')"
done; done
