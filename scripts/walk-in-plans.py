"""The gate's walk-in offline: held-out walk-in clips' actors, the planner's plans for them, tracked by a policy.

Each clip of `--test` (scripts/walk-in-clips.py: an actor walks onto the reactor's spot) is given to the planner (no
prompt, the clip's first frames as history: `humanx.planner.react`), and its plan is tracked by the policy in MuJoCo
with no assist and the actor's collisions on (`physics_reactors`, the page's physics). The shipped planner barely
moves its reactor out of the way, so a policy stands this only if it makes way on the actor's approach alone, which
is what the page's walk-in (tests/e2e/puppet-script.mjs at 26 s) asks of it. `--recorded` tracks the clips' own
reactors instead, who step aside or back.

Usage: python scripts/walk-in-plans.py [--policy public/models/policy.onnx] [--planner public/models/planner.onnx]
       [--test data/walk-in-test/test.npz] [--recorded]
Prints per clip whether the body stayed up and the closest the pelvises came (simulated, planned, recorded), then the
counts by the recorded reactor's way out (aside, back).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))

from humanx.cli import MODELS_DIR  # noqa: E402
from humanx.data.clip import ACTOR, REACTOR, DataError, load_clips  # noqa: E402
from humanx.planner.react import Planner, closest_pelvises, react  # noqa: E402
from humanx.policy.evaluate import PolicyError, physics_reactors  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", type=Path, default=MODELS_DIR / "policy.onnx")
    ap.add_argument("--planner", type=Path, default=MODELS_DIR / "planner.onnx")
    ap.add_argument("--test", type=Path, default=Path("data/walk-in-test/test.npz"))
    ap.add_argument("--recorded", action="store_true", help="track the clips' own reactors instead of the plans")
    a = ap.parse_args()
    try:
        clips = load_clips(a.test)
        planner = None if a.recorded else Planner(a.planner, seed=0)
        refs = [c.positions[:, REACTOR] if planner is None else react(planner, c) for c in clips]
        sims, up, _ = physics_reactors(clips, refs, a.policy)
    except (DataError, PolicyError, OSError) as e:
        print(f"walk-in-plans: {e}", file=sys.stderr)
        return 1
    by_way: dict[str, list[bool]] = {}
    for c, r, s, u in zip(clips, refs, sims, up):
        actor, way = c.positions[:, ACTOR], c.meta.get("variant", "?")
        by_way.setdefault(way, []).append(u)
        print(f"{way:>6} {'up  ' if u else 'fell'}  closest pelvises: simulated {closest_pelvises(s, actor):.2f} m, "
              f"tracked {closest_pelvises(r, actor):.2f}, recorded {closest_pelvises(c.positions[:, REACTOR], actor):.2f}")
    gaps = [closest_pelvises(s, c.positions[:, ACTOR]) for c, s, u in zip(clips, sims, up) if u]
    counts = ", ".join(f"{way} {sum(v)}/{len(v)}" for way, v in sorted(by_way.items()))
    print(f"{a.policy}: up in {sum(up)} of {len(up)} ({counts}); the closest pelvises of those up: "
          + (f"{np.mean(gaps):.2f} m" if gaps else "-"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
