"""When and how the simulated reactor left its reference, in a stream recorded in the page (bench/record-stream.mjs).

A replay (scripts/replay-stream.py) asks what another controller would do on the recorded references; this asks what
the recorded body did. Per window of seconds: the reference's pelvis speed and its highest ankle (a step), the
simulated pelvis's speed and its horizontal distance from the reference's, the actor's nearest approach, the share
of the reference's frames with a foot sliding on the floor, and the stand-ups so far. Read a fall backwards from its stand-up: whether the body left a still reference (it walked off)
or could not follow a moving one (it lagged), and how near the actor was.

Usage: python scripts/stream-timeline.py STREAM.json [--from 0] [--to end] [--window 1]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from humanx.policy.spec import load_spec
from humanx.policy.streams import StreamError, load_stream, stream_timeline

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("stream")
    ap.add_argument("--from", dest="start", type=float, default=0.0, help="seconds from the trace's start")
    ap.add_argument("--to", type=float, default=np.inf)
    ap.add_argument("--window", type=float, default=1.0, help="seconds per row")
    args = ap.parse_args()
    try:
        stream = load_stream(Path(args.stream))
    except StreamError as e:
        raise SystemExit(str(e)) from None
    spec = load_spec(ROOT / "public/models/humanoid.xml")
    rows = stream_timeline(stream, mujoco.MjModel.from_xml_path(spec.xml_path), spec.fps, args.window)
    print("    s | ref pelvis m/s | ref ankle up cm | ref foot slides | take-overs moving a planted foot | body m/s | body-ref m | actor m | stand-ups")
    for r in rows:
        if args.start <= r["t"] < args.to:
            print(f"{r['t']:5.1f} | {r['ref_speed']:14.2f} | {100 * r['ref_ankle_up']:15.1f} | "
                  f"{100 * r['ref_foot_slide']:14.0f}% | {100 * r['ref_takeover_jump']:31.0f}% | {r['body_speed']:8.2f} | "
                  f"{r['body_ref']:10.2f} | {r['actor']:7.2f} | {r['standups']:9d}")


if __name__ == "__main__":
    main()
