"""Fixture for the page's IK test: procedural clips' reactor on the sim body, joint positions and hinge angles.

tests/unit/ik-limbs.test.ts checks that the page's PoseIk, with its two-bone limbs, gives back the data's leg and arm
angles from the positions alone (the tracking policy learnt from those angles). The clips come from the generator
(same kind and seed, same clip), retargeted to the sim body as the policy's references are (`build_reference_set`).

Usage: python scripts/make-ik-fixture.py  (-> tests/unit/ik-limbs.fixture.json)
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from humanx import axes
from humanx.data.procedural.generate import GENERATOR_VERSION, generate_clip
from humanx.policy.reference import build_reference_set
from humanx.policy.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
CLIPS = [("walk_at", 1), ("handshake", 2), ("high_five", 3)]  # a walk, walks up and reaches: legs and arms
EVERY = 4  # frames


def main() -> None:
    spec = load_spec(ROOT / "public/models/humanoid.xml")
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    clips = [generate_clip(k, s) for k, s in CLIPS]
    refs = build_reference_set(model, spec, clips)
    dofs = [model.jnt_qposadr[model.joint(f"{n}_{a}").id] for n in spec.joint_names[1:] for a in "xyz"]
    frames = []
    for c, (kind, seed) in enumerate(CLIPS):
        s, n = refs.starts[c], refs.lengths[c]
        for t in range(s, s + n, EVERY):
            frames.append({"clip": f"{kind} {seed}", "pos": axes.from_mujoco(refs.pos[t].astype(np.float64)).ravel().round(5).tolist(),
                           "hinges": refs.qpos[t, dofs].round(5).tolist()})
    out = ROOT / "tests/unit/ik-limbs.fixture.json"
    out.write_text(json.dumps({"generator": GENERATOR_VERSION, "every": EVERY, "frames": frames}) + "\n")
    print(f"{out.relative_to(ROOT)}: {len(frames)} frames of {', '.join(f'{k} {s}' for k, s in CLIPS)}")


if __name__ == "__main__":
    main()
