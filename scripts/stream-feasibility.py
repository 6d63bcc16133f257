"""How much of a reference stream recorded in the page (bench/record-stream.mjs) the floor cannot give.

Each `reference` message (one plan, after IK and blending) is checked on its own, over the frames the
physics follows it for before the next plan replaces it (`--frames`, the planner's stride), so that the
switches between plans do not count: `mj_inverse` with contacts off gives the wrench the floor would have
to supply, and a frame is infeasible when its centre of pressure lies more than OUTSIDE_MARGIN outside
the feet that touch the floor (feasibility.py, the measure `humanx eval-policy` reports for test clips).

Usage: python scripts/stream-feasibility.py STREAM.json [STREAM.json ...] [--frames 10] [--windows 0,24,42]
Prints, per stream and window of seconds from the stream's first plan: the share of infeasible frames,
and the lowest reference pelvis height.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from humanx.policy.feasibility import OUTSIDE_MARGIN, cop_outside_support
from humanx.policy.reference import qpos_from_page, qvel_from_qpos
from humanx.policy.spec import load_spec
from humanx.policy.streams import StreamError, load_stream

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("streams", nargs="+")
    ap.add_argument("--frames", type=int, default=10, help="frames of each plan that count (the stride)")
    ap.add_argument("--windows", default="0,24,42", help="window starts, seconds from the first plan")
    args = ap.parse_args()
    spec = load_spec(ROOT / "public/models/humanoid.xml")
    model, fps = mujoco.MjModel.from_xml_path(spec.xml_path), spec.fps
    starts = [float(s) for s in args.windows.split(",")]
    for path in args.streams:
        try:
            stream = load_stream(Path(path))
        except StreamError as e:
            raise SystemExit(str(e)) from None
        msgs = [m for m in stream["messages"] if m["type"] == "reference"]
        t0 = msgs[0]["t0"]
        rows = {s: ([], []) for s in starts}
        for m in msgs:
            q = qpos_from_page(model, stream["dofs"], m["data"])[: args.frames]
            if len(q) < 3:
                continue
            out = cop_outside_support(model, q, qvel_from_qpos(model, q, 1 / fps), fps)[1:-1]  # (0 at the end frames)
            window = max(s for s in starts if s <= max(m["t0"] - t0, starts[0]))
            rows[window][0].extend(out > OUTSIDE_MARGIN)
            rows[window][1].append(q[:, 2].min())
        ends = starts[1:] + [None]
        cells = [f"{s:g}–{'end' if e is None else f'{e:g} s'}: {100 * np.mean(bad):.1f} % infeasible, pelvis ≥ {min(low):.2f} m"
                 for (s, (bad, low)), e in zip(rows.items(), ends) if bad]
        print(f"{path}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
