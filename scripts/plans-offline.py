"""What the page's loop adds to the planner's own plans: recorded histories handed to the offline planner.

A stream recorded with `node bench/record-stream.mjs --plans` holds every plan request's history (what the
planner worker was asked) and the reactor frames of every plan the page followed (the planner's answer after
the worker's own steps: anchoring over the floor, grounding, FootSteps). This script plans from each recorded
history again with the exported planner (planner.onnx + planner.json, the sidecar's DDIM loop; `--seeds`
draws), and prints, per window of seconds, how far the pelvis moved over one stride in the page's plans and
in the offline planner's: over the floor (towards the actor, + closer) and up (+) or down. A page step that the
offline planner does not make on the same history is the page's own (it found the steps' bob ratcheting the
plans into a crouch, docs/planner/README.md).

Usage: PYTHONPATH=training python scripts/plans-offline.py STREAM.json [--seeds 4] [--windows 0,24,36,48]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from humanx.data.clip import ACTOR, REACTOR, DataError
from humanx.planner import representation as R
from humanx.planner.react import Planner

ROOT = Path(__file__).resolve().parent.parent


def step(history: np.ndarray, reactor: np.ndarray, stride: int) -> tuple[float, float, float]:
    """Pelvis motion from the history's last frame to the plan's frame `stride`: (towards the actor, sideways, up)."""
    last, pelvis = history[-1, REACTOR, 0], reactor[stride - 1, 0]
    d, to = pelvis - last, history[-1, ACTOR, 0] - last
    to = to[[0, 2]] / max(np.linalg.norm(to[[0, 2]]), 1e-9)
    return float(d[[0, 2]] @ to), float(abs(d[0] * to[1] - d[2] * to[0])), float(d[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("stream")
    ap.add_argument("--planner", default=str(ROOT / "public/models/planner.onnx"))
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--windows", default="0,24,36,48", help="window starts, seconds from the first request")
    args = ap.parse_args()
    try:
        stream = json.loads(Path(args.stream).read_text())
        plans = stream["plans"]
        asked, followed = plans["asked"], {p["id"]: p for p in plans["followed"]}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{args.stream}: no recorded plans ({type(e).__name__}: {e}); record with --plans") from None
    if stream.get("prompt"):
        raise SystemExit(f"{args.stream}: recorded with the prompt {stream['prompt']!r}; this compares unprompted plans only")
    try:
        planner = Planner(Path(args.planner))
    except DataError as e:
        raise SystemExit(str(e)) from None
    H, S = planner.H, planner.stride
    starts = [float(s) for s in args.windows.split(",")]
    t0 = asked[0]["at"]
    rows: dict[float, list] = {s: [] for s in starts}
    for a in asked:
        if a["id"] not in followed:
            continue  # dropped (a reset came in between) or not seen by the recorder's 50 ms poll
        history = np.asarray(a["history"], np.float32).reshape(H, 2, -1, 3)
        page = step(history, np.asarray(followed[a["id"]]["reactor"]), S)
        offline = []
        for seed in range(args.seeds):
            planner.rng = np.random.default_rng(seed)
            offline.append(step(history, R.anchor_reactor(planner.plan(history, None), history)[:, REACTOR], S))
        rows[max(s for s in starts if s <= max(a["at"] - t0, starts[0]))].append((page, np.mean(offline, 0)))
    print(f"{args.stream}: pelvis per {S}-frame stride, page plans | offline planner on the same histories "
          f"({args.seeds} seeds), mean (mm): towards the actor / sideways / up")
    for (s, r), e in zip(rows.items(), starts[1:] + [None]):
        if not r:
            continue
        page, off = (1e3 * np.mean([x[k] for x in r], 0) for k in (0, 1))
        print(f"  {s:g}–{'end' if e is None else f'{e:g} s'} ({len(r)} plans): page {page[0]:+.1f} / {page[1]:.1f} / {page[2]:+.1f}"
              f" | offline {off[0]:+.1f} / {off[1]:.1f} / {off[2]:+.1f}")


if __name__ == "__main__":
    main()
