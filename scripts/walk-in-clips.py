"""Clips of an actor who walks onto the reactor's spot from a step or two away, and a reactor who makes way in time.

The page's quality gate (tests/e2e/puppet-script.mjs, 26 s) walks the actor from about 1 m at 1 m/s onto the spot
where the reactor's pelvis stands. The generator never shows that: its walk_at kind starts 2.3-3 m apart and the actor
stops 1.5 m or more short, and the only clips that end closer are hugs, where the reactor stays. A planner trained on
it stands still and is bulldozed (docs/planner/README.md, session 41). Here the actor starts 0.8-1.4 m away and, after 2-9 s
of both standing, walks onto the reactor's spot; the reactor, 130-330 ms after the actor sets off (quicker than the generator's 150-500 ms:
there is no time for more), side-steps back and away (60 %) or backs up quickly, facing the actor. A clip whose two
pelvises come closer than --keep metres is dropped and the next seed drawn. Kind "walk_in" (for kind_weights), with
walk_at's prompts; seeds from 600000 on, apart from `humanx data`'s and scripts/long-idle-clips.py's (a test set:
--seed 700000 --split test, for `humanx answers`' make-way line).

Run it against the generator the planner's data came from; the shipped planner's is procedural-1.1:

  git worktree add /tmp/gen11 3f142bd
  PYTHONPATH=/tmp/gen11/training python scripts/walk-in-clips.py --out data/walk-in/train.npz
  PYTHONPATH=/tmp/gen11/training python scripts/walk-in-clips.py --out data/walk-in-test/test.npz --count 20 --seed 700000 --split test
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import humanx.data.procedural.generate as generate
import humanx.data.procedural.kinds as kinds
import humanx.data.procedural.prompts as prompts
from humanx.data.clip import FPS, save_clips
from humanx.data.procedural.motion import heading, yaw_of

KIND = "walk_in"


def walk_in(sc: kinds.Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    # most of a clip stands still a step apart: a planner shown only the retreat learns that a close actor means one
    # (the idle minute in the page fell 3.75 times against 1.25 with the actor idle, session 42)
    cue = int(rng.uniform(2.0, 9.0) * FPS)
    resp = cue + int(rng.integers(4, 10))
    sc.mark(cue, resp)
    u = r.center(0) - a.center(0)
    u /= np.linalg.norm(u)
    to_a = float(yaw_of(-u))
    spot = r.center(0) + u * rng.uniform(-0.15, 0.1)
    end_a = a.walk_path(cue, [spot[[0, 2]]], float(yaw_of(u)), step_len=rng.uniform(0.5, 0.6), period=rng.uniform(0.48, 0.55))
    variant = "aside" if rng.random() < 0.6 else "back"
    sc.meta["variant"] = variant
    if variant == "aside":
        lat = heading(to_a + np.pi / 2) * rng.choice([-1.0, 1.0]) * rng.uniform(0.6, 0.8) * r.s
        goal = r.center(0) + lat + u * rng.uniform(0.15, 0.35) * r.s
        period = rng.uniform(0.36, 0.42)
    else:
        goal = r.center(0) + u * rng.uniform(0.9, 1.2) * r.s
        period = rng.uniform(0.34, 0.4)
    moved = r.walk_to(resp, goal[[0, 2]], to_a, face_yaw=to_a, period=period)
    # then face where the actor stopped
    end_r = r.turn_to(max(moved, end_a), float(yaw_of(a.center(end_a) - r.center(moved))))
    a.prepare(), r.prepare()
    sc.end = max(end_a, end_r) + int(rng.uniform(1.5, 3.0) * FPS)
    kinds._finish_gaze(sc)


def closest_pelvises(clip) -> float:
    # humanx.planner.react.closest_pelvises measures the same, but the humanx on PYTHONPATH is the old generator's
    d = clip.positions[:, 0, 0, [0, 2]] - clip.positions[:, 1, 0, [0, 2]]
    return float(np.linalg.norm(d, axis=-1).min())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help=".npz to write")
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--keep", type=float, default=0.45, help="the closest the two pelvises may come (m)")
    ap.add_argument("--seed", type=int, default=600000, help="the first clip seed")
    ap.add_argument("--split", default="train", choices=("train", "val", "test"))
    args = ap.parse_args()
    kinds.SCRIPTS[KIND] = (walk_in, (0.8, 1.4))
    kinds.T_MAX = generate.T_MAX = int(12 * FPS)  # generate.py imported its own copy
    prompts._TABLE[KIND] = prompts._TABLE["walk_at"]
    clips, gaps, seed, dropped = [], [], args.seed, 0
    while len(clips) < args.count:
        c = generate.generate_clip(KIND, seed)
        seed += 1
        gap = closest_pelvises(c)
        if gap < args.keep:
            dropped += 1
            continue
        c.meta["split"] = args.split
        clips.append(c)
        gaps.append(gap)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_clips(Path(args.out), clips)
    print(f"wrote {len(clips)} walk-in clips ({clips[0].meta['generator']}; {dropped} dropped closer than {args.keep} m; "
          f"closest pelvises median {np.median(gaps):.2f} m; {sum(c.frames for c in clips) / FPS / 60:.1f} min) to {args.out}")


if __name__ == "__main__":
    main()
