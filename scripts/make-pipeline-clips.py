"""Test clips for bench/pipeline-clips.mjs: each reactor on the sim body as the policy's references have it.

Per clip: the reactor's joint positions (Y-up, the sim body's: what a perfect planner would plan), its qpos and
first qvel (MuJoCo: the clip's own angles, and the start state), and the actor's joints (Y-up).

Usage: python scripts/make-pipeline-clips.py [--data data/procedural/test.npz] [--out data/pipeline-clips.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np

from humanx import axes
from humanx.data.clip import load_clips
from humanx.policy.reference import build_reference_set
from humanx.policy.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT / "data/procedural/test.npz")
    ap.add_argument("--out", type=Path, default=ROOT / "data/pipeline-clips.json")
    a = ap.parse_args()
    clips = load_clips(a.data)
    spec = load_spec(ROOT / "public/models/humanoid.xml")
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    refs = build_reference_set(model, spec, clips)
    out = []
    for c, clip in enumerate(clips):
        s, n = refs.starts[c], refs.lengths[c]
        yup = lambda v: axes.from_mujoco(v.astype(np.float64)).reshape(n, -1).round(5).tolist()  # noqa: E731
        out.append({"kind": clip.kind, "reactor": yup(refs.pos[s : s + n]), "actor": yup(refs.actor[s : s + n]),
                    "qpos": refs.qpos[s : s + n].round(6).tolist(), "qvel0": refs.qvel[s].round(6).tolist()})
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"data": str(a.data), "clips": out}))
    print(f"{a.out}: {len(out)} clips, {int(refs.lengths.sum())} frames")


if __name__ == "__main__":
    main()
