"""Planner roll-outs as tracking references: what the policy follows in the page.

The page feeds the policy the planner's plans, not clean data: foot sliding,
jitter, a reactor that walks too close. So, as the paper does (B.2: reference
motions from the data set first, then planner roll-outs), the last part of
training tracks planner outputs. `rollout_clips` rolls the exported planner out
over data-set clips (offline reaction, `planner.react`, the clip's real actor,
half of them prompted with the clip's own text) and turns the planned reactor
joints into hinge angles (per-joint Kabsch swing, `data.bvh.positions_to_rotations`,
then x-y-z Euler angles unwrapped over time), so the clip is a reference
`ReferenceSet` accepts. The actor keeps its recorded motion and angles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..body import make_skeleton
from ..body.skeleton import forward_kinematics
from ..data.bvh import positions_to_rotations
from ..data.clip import REACTOR, Clip
from ..data.procedural.ik import matrix_to_euler_xyz
from ..planner.react import Planner, react


def angles_from_positions(positions: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, 22, 3) Y-up joints -> hinge angles (T, 22, 3) (row 0 zero), root position (T, 3), root rotation (T, 3, 3)."""
    skel = make_skeleton(round(float(height), 2))
    local = positions_to_rotations(positions.astype(np.float64), skel.rest, skel.parents)
    angles = np.unwrap(matrix_to_euler_xyz(local), axis=0)  # no 2π jumps: the reference's velocities stay sane
    angles[:, 0] = 0.0
    return angles, positions[:, 0].astype(np.float64), local[:, 0]


def reference_clip(clip: Clip, reactor: np.ndarray, prompt: str | None, source: str) -> tuple[Clip, float]:
    """`clip` with its reactor replaced by `reactor` (T, 22, 3) as angles (the actor untouched); and the
    angle conversion's mean FK error (m)."""
    angles, root_pos, root_rot = angles_from_positions(reactor, clip.heights[REACTOR])
    skel = make_skeleton(round(float(clip.heights[REACTOR]), 2))
    fk, _ = forward_kinematics(skel, root_pos, root_rot, angles)
    pos, ang, rp, rr = (np.array(x, copy=True) for x in (clip.positions, clip.angles, clip.root_pos, clip.root_rot))
    pos[:, REACTOR], ang[:, REACTOR], rp[:, REACTOR], rr[:, REACTOR] = fk, angles, root_pos, root_rot
    out = Clip(positions=pos.astype(np.float32), texts=[prompt] if prompt else [], kind=clip.kind, source=source,
               heights=clip.heights, angles=ang.astype(np.float32), root_pos=rp.astype(np.float32),
               root_rot=rr.astype(np.float32), meta={**clip.meta, "rollout_of": clip.kind, "prompt": prompt or ""})
    return out, float(np.linalg.norm(fk - reactor, axis=-1).mean())


def rollout_clips(planner_path: Path, clips: list[Clip], stride: int | None = None, prompted: float = 0.5, seed: int = 0,
                  progress: bool = True) -> tuple[list[Clip], dict]:
    """One planner roll-out per clip; returns the clips and the mean FK error of the angle conversion (m)."""
    planner = Planner(Path(planner_path), seed=seed)
    rng = np.random.default_rng(seed)
    out, fk_err = [], []
    for c in tqdm(clips, desc="planner roll-outs", disable=not progress):
        prompt = c.texts[0] if c.texts and rng.random() < prompted else None
        ref, err = reference_clip(c, react(planner, c, prompt, stride, start="clip"), prompt, "planner-rollout")
        out.append(ref)
        fk_err.append(err)
    return out, {"clips": len(out), "fk_error_m": float(np.mean(fk_err)) if fk_err else 0.0,
                 "planner": str(planner_path), "stride": stride or planner.stride, "prompted_share": prompted, "seed": seed}
