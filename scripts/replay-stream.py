"""Replays a reference stream recorded in the page (bench/record-stream.mjs) in Python MuJoCo.

The page's `reference` messages (Y-up root pose + hinge angles in skeleton.json's dof order,
30 fps, each replacing what was queued from its t0 on) become one reference clip: at every
control step the latest message that has started, at that step's frame. The recorded actor
(the trace's joints, interpolated to each control step) is y_real and ŷ. The reactor starts on
the stream's first frame and is tracked, without root assist, by a policy.onnx, by the balance
teacher or by the look-ahead teacher; after a fall it is put back on the reference's frame there,
as the page stands it up.
`--hold S` appends S seconds of the stream's last frame (does a pose that the stream ends in
stay held?). `--from A --to B` replays only that cut, and `--offset M --directions N` starts it with the body M m
off the reference's pelvis, in N directions around it (each a run): does a body a few cm off the page's plans stand,
or walk off as in the page (docs/policy/README.md, session 27)? `--leash R --leash-return V --leash-anchor J..` replays with another
reference leash than the sidecar's (policy.json's observation.ref_leash; 0: off); `--actor-away M` moves the recorded
actor M m off (a person who walked away), `--reach R` observes it with another reach (observation.actor_reach). The
frames ahead that the policy observes come from the plan queued at each step, as in the page (`--window stream`: from
the plans that replaced it, as every replay before 2026-12-23 had them).

One replay is chaotic: a 1.5 % change in one teacher gain moved two recordings' falls before 45 s from
4 and 7 to 9 and 11. `--seeds N --noise 0.02` replays each controller N times with that much Gaussian noise
on its actions (seeds 1..N) and prints the falls per run, the spread that a change has to beat. Where the
reference's own head is below the fall line (plans that lie down), no fall is counted.

Usage: python scripts/replay-stream.py STREAM.json [--policy public/models/policy.onnx] [--teacher] [--lookahead]
       [--no-policy] [--hold 0] [--seeds 1] [--noise 0] [--from 0] [--to end] [--offset 0 --directions 1]
       [--leash R --leash-return V --leash-anchor J..] [--actor-away M] [--reach R] [--window page|stream]
Prints, per controller and run: the lowest head height, the largest pelvis distance to the reference,
and when it fell (head below the fall line); with several runs, the falls of each.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.evaluate import onnx_policy, policy_spec
from humanx.policy.lookahead import LookaheadTeacher
from humanx.policy.reference import build_reference_set
from humanx.policy.spec import FALL_HEAD_FRAC, leash_json, reach_json
from humanx.policy.streams import StreamError, load_stream, stream_clip, stream_qpos, stream_window
from humanx.policy.teacher import BalanceTeacher

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("stream")
    ap.add_argument("--policy", default=str(ROOT / "public/models/policy.onnx"))
    ap.add_argument("--teacher", action="store_true", help="also run the balance teacher")
    ap.add_argument("--lookahead", action="store_true", help="also run the look-ahead teacher (~34x slower)")
    ap.add_argument("--no-policy", action="store_true", help="leave the policy out (with --teacher / --lookahead)")
    ap.add_argument("--hold", type=float, default=0.0, help="seconds of the last frame appended")
    ap.add_argument("--seeds", type=int, default=1, help="runs per controller")
    ap.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise added to each action")
    ap.add_argument("--from", dest="start", type=float, default=0.0, help="s from the stream's first plan: replay from the reference's frame here")
    ap.add_argument("--to", type=float, default=np.inf, help="s: and up to here")
    ap.add_argument("--offset", type=float, default=0.0, help="m: the body starts this far off the reference's pelvis")
    ap.add_argument("--directions", type=int, default=1, help="with --offset: runs, the offset turned evenly around")
    ap.add_argument("--leash", type=float, default=None, help="m: the reference's leash radius (default: the sidecar's)")
    ap.add_argument("--window", choices=("page", "stream"), default="page",
                    help="the reference frames ahead that the policy observes: from the plan queued at each step, as in "
                         "the page (default), or from the stream's later plans (before 2026-12-23)")
    ap.add_argument("--leash-return", type=float, default=None, help="m/s: the leash's return speed (default: the sidecar's)")
    ap.add_argument("--leash-anchor", nargs="+", default=None, metavar="JOINT",
                    help="the joints the leash measures (default: the sidecar's)")
    ap.add_argument("--actor-away", type=float, default=0.0, help="m: the recorded actor moved this far along x (a person who walked off)")
    ap.add_argument("--reach", type=float, default=None, help="m: the actor's reach (observation.actor_reach; default: the sidecar's)")
    args = ap.parse_args()
    if args.directions < 1 or args.offset < 0 or not args.start < args.to:
        raise SystemExit("replay-stream: need --directions >= 1, --offset >= 0 and --from < --to")
    try:
        stream = load_stream(Path(args.stream))
    except StreamError as e:
        raise SystemExit(str(e)) from None
    spec = policy_spec(ROOT / "public/models/humanoid.xml", Path(args.policy))
    spec = replace(spec, ref_leash=spec.ref_leash if args.leash is None else args.leash,
                   ref_leash_return=spec.ref_leash_return if args.leash_return is None else args.leash_return,
                   ref_leash_anchor=spec.ref_leash_anchor if args.leash_anchor is None else tuple(args.leash_anchor),
                   actor_reach=spec.actor_reach if args.reach is None else args.reach)
    try:  # the sidecar's checks, for the values given here
        leash_json(spec.ref_leash, spec.ref_leash_return, spec.ref_leash_anchor, spec.joint_names)
        reach_json(spec.actor_reach)
    except ValueError as e:
        raise SystemExit(f"replay-stream: {e}") from None
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    qpos = stream_qpos(stream, model, spec.fps, int(round(args.hold * spec.fps)))
    first = int(round(args.start * spec.fps))
    if first >= len(qpos) - 1:
        raise SystemExit(f"replay-stream: --from {args.start:g} s is past the stream's end ({len(qpos) / spec.fps:.1f} s)")
    T = min(len(qpos), int(round(args.to * spec.fps)) + 1) if np.isfinite(args.to) else len(qpos)
    clip = stream_clip(stream, T, spec.fps)
    refs = build_reference_set(model, spec, [clip], qpos=[qpos[:T]])  # the stream is already the sim body's qpos
    refs.actor = refs.actor + np.array([args.actor_away, 0.0, 0.0])  # ŷ and y_real both
    if args.window == "page":
        refs.window = stream_window(stream, model, spec.fps, spec.ref_offsets, [model.body(n).id for n in spec.joint_names], T)
    print(f"{args.stream}: control steps {first}-{T - 1} ({first / spec.fps:.1f}-{(T - 1) / spec.fps:.1f} s from its first plan, "
          f"{args.hold:g} s of held last frame after it)")
    fall_line = FALL_HEAD_FRAC * spec.height
    head = spec.joint_names.index("head")
    ref_down = refs.pos[:, head, 2] < fall_line  # the reference itself lies down there: not a fall of the controller's
    if ref_down.any():
        print(f"  the reference's own head is below the fall line in {ref_down.sum() / spec.fps:.1f} s of it (no falls counted there)")

    def replay(who: str, seed: int, direction: float) -> tuple[float, float, list[float]]:
        env = TrackingEnv(spec, refs, EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False))
        shift = np.array([[args.offset * np.cos(direction), args.offset * np.sin(direction), 0.0]])
        env.start_at(np.array([0]), shift, frames=np.array([first]))
        if who == "policy":
            act = onnx_policy(Path(args.policy), spec)
        else:
            teacher = BalanceTeacher(env) if who == "teacher" else LookaheadTeacher(env)

            def act(_obs: np.ndarray) -> np.ndarray:  # the teacher reads the env's state, not the observation
                return teacher.actions()
        rng = np.random.default_rng(seed)
        obs, rows, falls = env.observe(), [], []
        for t in range(first + 1, T):
            a = act(obs)
            obs = env.step(a + args.noise * rng.standard_normal(a.shape) if args.noise else a)[0]
            env.drain_transitions()
            d = env.datas[0]
            rows.append((d.xpos[env.body_ids[head], 2], np.linalg.norm(d.xpos[env.pelvis, :2] - refs.pos[t, 0, :2])))
            if rows[-1][0] < fall_line and not ref_down[t] and t + 1 < T:
                falls.append(t / spec.fps)
                env.frame[0], env.steps[0] = t, 0  # a new episode there (the look-ahead chooses anew)
                env._begin(np.array([0]))
                obs = env.observe()
        rows = np.array(rows)
        return rows[:, 0].min(), rows[:, 1].max(), falls

    for who in (["policy"] if not args.no_policy else []) + (["teacher"] if args.teacher else []) + (
            ["lookahead"] if args.lookahead else []):
        counts = []
        runs = [(seed, d) for seed in range(1, args.seeds + 1) for d in range(args.directions)]
        for seed, d in runs:
            lowest, far, falls = replay(who, seed, 2 * np.pi * d / args.directions)
            counts.append(len(falls))
            run = f" (seed {seed}" + (f", offset at {360 * d / args.directions:.0f}°" if args.offset else "") + ")" if len(runs) > 1 else ""
            print(f"  {who}{run}: lowest head {lowest:.2f} m, pelvis up to {far:.2f} m from the reference, "
                  + (f"fell {len(falls)} times, at {', '.join(f'{t:.1f}' for t in falls)} s" if falls else "did not fall"))
        if len(runs) > 1:
            print(f"  {who}: falls per run {counts}, mean {np.mean(counts):.1f} ± {np.std(counts):.1f}")


if __name__ == "__main__":
    main()
