"""A walk-in as the training env makes it, without the page: does a policy (or the look-ahead teacher) stand it?

Each run is a still 3 s window of `generate_clip("idle", seed)`, tracked with no assist and the actor's collisions on,
while the captured actor glides over the floor (EnvConfig.walk_in_*) at SPEED m/s onto the spot where the body's pelvis
stood (no gap), the gate's walk-in (tests/e2e/puppet-script.mjs) without its walking legs and the page's plans. A
policy that stands these but falls in `bench/gate-node.mjs` falls on what the glide leaves out (session 38).

Usage: python scripts/walk-in-probe.py [--xml public/models/humanoid.xml] [--policy public/models/policy.onnx | teacher]
       [--seeds 6] [--speeds 0.6 1.0] [--retreat M [--retreat-over S] [--aside]] [--back-steps N]
Prints per run the closest pelvis-to-pelvis distance and the lowest head height, then how many runs stood.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))

from humanx.cli import MODELS_DIR  # noqa: E402
from humanx.data.procedural import generate_clip  # noqa: E402
from humanx.policy.env import (WALK_BEGIN, WALK_COLUMNS, WALK_GAP, WALK_HOLD, WALK_SPEED, EnvConfig,  # noqa: E402
                               TrackingEnv)
from humanx.policy.evaluate import PolicyError, onnx_policy, policy_spec  # noqa: E402
from humanx.policy.lookahead import LookaheadConfig, LookaheadTeacher  # noqa: E402
from humanx.policy.recovery import still_windows  # noqa: E402
from humanx.policy.reference import build_reference_set  # noqa: E402
from humanx.policy.spec import load_spec  # noqa: E402

STEPS = 90  # the window's 3 s at 30 Hz


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--xml", type=Path, default=MODELS_DIR / "humanoid.xml")
    ap.add_argument("--policy", default=str(MODELS_DIR / "policy.onnx"), help="a policy.onnx, or 'teacher'")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0])
    ap.add_argument("--retreat", type=float, default=0.0,
                    help="m: the reference moved this far away from the actor as the walk begins (a target out of its way)")
    ap.add_argument("--retreat-over", type=float, default=0.0, help="s: the retreat grows to --retreat over this long (0: at once)")
    ap.add_argument("--aside", action="store_true", help="retreat square to the actor's path (to its right) instead of along it")
    ap.add_argument("--back-steps", type=int, default=0,
                    help="the teacher also weighs swing and pelvis shifts of 3 .. 2 + N units back (LookaheadConfig.candidates)")
    args = ap.parse_args()
    candidates = LookaheadConfig.candidates + tuple((-(3 + k), 0) for k in range(args.back_steps))
    teacher = args.policy == "teacher"
    try:
        spec = load_spec(args.xml) if teacher else policy_spec(args.xml, Path(args.policy))
        act = None if teacher else onnx_policy(Path(args.policy), spec)
    except (PolicyError, OSError, ValueError) as e:
        print(f"walk-in-probe: {e}", file=sys.stderr)
        return 1
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    stood = runs = 0
    for seed in range(args.seeds):
        window = still_windows([generate_clip("idle", seed)], STEPS + 1, spec.fps, 0.05, 1)
        if not window:
            continue
        for speed in args.speeds:
            env = TrackingEnv(spec, build_reference_set(model, spec, window),
                              EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False,
                                        actor_collisions=True, episode_frames=10 * STEPS))
            env.start_at(np.array([0]))
            walk = np.full(WALK_COLUMNS, -1.0)
            walk[[WALK_BEGIN, WALK_SPEED, WALK_GAP, WALK_HOLD]] = (0, speed, 0.0, STEPS)
            env.walk_in[0] = walk
            away = env.datas[0].xpos[env.pelvis][:2] - env.real_hist[0, -1, 0, :2]
            away /= np.linalg.norm(away)
            if args.aside:
                away = np.array([away[1], -away[0]])
            look = LookaheadTeacher(env, cfg=LookaheadConfig(end_speed_cost=0.0, candidates=candidates)) if teacher else None
            closest, low = np.inf, np.inf
            for k in range(STEPS):
                if args.retreat:  # (set anew each step, over a policy's leash)
                    env.ref_shift[0] = args.retreat * min(1.0, (k + 1) / max(args.retreat_over * spec.fps, 1)) * away
                env.step(look.actions() if teacher else act(env.observe()))
                pelvis = env.datas[0].xpos[env.pelvis]
                closest = min(closest, float(np.linalg.norm(env.real_hist[0, -1, 0, :2] - pelvis[:2])))
                low = min(low, float(env.datas[0].xpos[env.head, 2]))
            up = low > env.cfg.fall_head_frac * spec.height
            stood, runs = stood + up, runs + 1
            print(f"seed {seed}, {speed:.1f} m/s: closest {closest:.2f} m, lowest head {low:.2f} m"
                  + ("" if up else " (fell)"))
    print(f"{args.policy} on {args.xml}: stood {stood} of {runs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
