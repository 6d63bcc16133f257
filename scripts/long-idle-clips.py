"""Idle clips longer than the generator makes them, for `TrainConfig.long_windows` (the planner's long roll-outs).

The procedural generator cuts every clip to at most `kinds.T_MAX` frames (8 s). An idle clip (both people stand, sway,
breathe and glance at each other) has nothing that ends, so its script runs to any length: this raises T_MAX and
generates `--count` idle clips of `--seconds`, marked as training clips, with seeds from 500000 on (apart from
`humanx data`'s). Run it against the generator the planner's data came from; the shipped planner's is procedural-1.1:

  git worktree add /tmp/gen11 3f142bd
  PYTHONPATH=/tmp/gen11/training python scripts/long-idle-clips.py --out data/idle-long/train.npz

Then a data folder that holds both, e.g. data/g11-long/ with links to data/procedural-1.1/{train,val}.npz and this file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import humanx.data.procedural.generate as generate
import humanx.data.procedural.kinds as kinds
from humanx.data.clip import FPS, save_clips


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help=".npz to write")
    ap.add_argument("--count", type=int, default=160)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    kinds.T_MAX = generate.T_MAX = int(round(args.seconds * FPS))  # generate.py imported its own copy
    clips = [generate.generate_clip("idle", 500000 + s) for s in range(args.count)]
    for c in clips:
        c.meta["split"] = "train"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_clips(Path(args.out), clips)
    print(f"wrote {len(clips)} idle clips of {clips[0].frames} frames ({generate.GENERATOR_VERSION}) to {args.out}")


if __name__ == "__main__":
    main()
