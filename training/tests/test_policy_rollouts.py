"""Planner roll-outs become tracking references: positions -> hinge angles that reproduce them."""

from __future__ import annotations

import mujoco
import numpy as np

from humanx.body import make_skeleton
from humanx.body.skeleton import forward_kinematics
from humanx.cli import MODELS_DIR, main
from humanx.data.clip import REACTOR, load_clips, save_clips
from humanx.data.procedural import generate_clip
from humanx.policy.reference import build_reference_set
from humanx.policy.rollouts import angles_from_positions
from humanx.policy.spec import load_spec


def test_angles_from_positions_reproduce_a_clip_and_have_no_wraps():
    c = generate_clip("wave", 5)
    a, rp, rr = angles_from_positions(c.positions[:, REACTOR], c.heights[REACTOR])
    fk, _ = forward_kinematics(make_skeleton(round(c.heights[REACTOR], 2)), rp, rr, a)
    assert np.abs(fk - c.positions[:, REACTOR]).max() < 1e-4
    assert np.abs(np.diff(a, axis=0)).max() < 1.0  # unwrapped: no 2π jumps between frames
    # a different pose gives different angles: the check above can fail
    b, _, _ = angles_from_positions(generate_clip("bow", 5).positions[: len(a), REACTOR], c.heights[REACTOR])
    assert np.abs(a[: len(b)] - b).mean() > 0.01


def test_cli_rolls_the_planner_out_into_references_the_env_accepts(tmp_path):
    src, out = tmp_path / "clips.npz", tmp_path / "rollouts.npz"
    save_clips(src, [generate_clip(k, 11) for k in ("handshake", "idle")])
    assert main(["policy-rollouts", "--data", str(src), "--out", str(out), "--clips", "0"]) == 0
    clips = load_clips(out)
    assert [c.source for c in clips] == ["planner-rollout"] * 2 and all(c.angles is not None for c in clips)
    original = load_clips(src)
    # the actor is the recorded one; the reactor is the planner's (it differs from the data after the history)
    assert np.array_equal(clips[0].positions[:, 1 - REACTOR], original[0].positions[:, 1 - REACTOR])
    assert np.abs(clips[0].positions[40:, REACTOR] - original[0].positions[40:, REACTOR]).mean() > 0.005
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, clips)
    assert refs.clips == 2 and np.isfinite(refs.qvel).all()
