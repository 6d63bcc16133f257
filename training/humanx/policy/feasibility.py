"""Can a body on this floor follow a reference at all? The centre of pressure its motion asks for.

A reference is kinematics only. Inverse dynamics (MuJoCo's `mj_inverse`, contacts switched off) gives
the external wrench that the reactor would need at each frame to move exactly so. With no assist,
only the floor can supply that wrench, and it can do so only at a centre of pressure (CoP) inside
the convex hull of the foot geoms that touch the floor (and only by pushing: F_z > 0). How far the
CoP lies outside that hull is a lower bound on how far the frame is from being feasible. A tracker
has to depart from the reference by about that much, whatever its controller. Angular momentum is
included, because the wrench covers every body.

Measured on the procedural test clips (generator 1.2, `humanx eval-policy`, docs/policy/README.md):
the standing and gesturing kinds stay inside the hull. The kinds where the reactor steps ask for a
CoP 0.1-0.37 m outside it on single frames at lift-off and landing.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .reference import ReferenceSet

FLOOR_TOLERANCE = 0.02  # m: a foot-box corner this close to the floor counts as touching it
OUTSIDE_MARGIN = 0.03  # m: what the summary counts as a frame the floor cannot give


def _foot_geoms(model: mujoco.MjModel) -> list[int]:
    bodies = {model.body(f"{side}_{part}").id for side in ("left", "right") for part in ("ankle", "foot")}
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
    if not geoms or any(model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX for g in geoms):
        raise ValueError("feasibility: the feet must be box geoms (their corners make the support polygon)")
    return geoms


_CORNERS = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)


def distance_outside(points: np.ndarray, p: np.ndarray) -> float:
    """Distance (m) of 2-D point p outside the convex hull of `points` (K, 2); 0 inside, inf without a polygon."""
    if len(points) < 3:
        return np.inf
    try:
        hull = points[ConvexHull(points).vertices]  # counter-clockwise
    except QhullError:  # collinear corners: a foot on its edge
        return np.inf
    a, b = hull, np.roll(hull, -1, axis=0)
    edge, rel = b - a, p - a
    if np.all(edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0] >= 0):
        return 0.0
    t = np.clip(np.sum(rel * edge, 1) / np.sum(edge * edge, 1), 0.0, 1.0)
    return float(np.min(np.linalg.norm(rel - t[:, None] * edge, axis=1)))


def inverse_frames(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, fps: float,
                   disable: int = mujoco.mjtDisableBit.mjDSBL_CONTACT) -> Iterator[tuple[int, mujoco.MjData]]:
    """Each frame of one clip after `mj_inverse` with `disable` switched off (contacts, by default): yields (frame,
    data), where `data.qfrc_inverse` is what the joints and the free joint must supply to move exactly so.
    Accelerations are central differences of qvel (one-sided at the ends, zero for a single frame)."""
    flags = model.opt.disableflags
    model.opt.disableflags = flags | disable
    d = mujoco.MjData(model)
    qacc = np.gradient(qvel, 1.0 / fps, axis=0) if len(qvel) > 1 else np.zeros_like(qvel)
    try:
        for f in range(len(qpos)):
            d.qpos[:], d.qvel[:], d.qacc[:] = qpos[f], qvel[f], qacc[f]
            mujoco.mj_inverse(model, d)
            yield f, d
    finally:
        model.opt.disableflags = flags


def cop_outside_support(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, fps: float) -> np.ndarray:
    """(T,) m: how far the CoP that the reference asks for lies outside its feet's support polygon (0 = feasible;
    inf where it would need the floor to pull or no foot touches it). End frames (one-sided differences) are 0."""
    pelvis = model.body("pelvis").id
    geoms = _foot_geoms(model)
    out = np.zeros(len(qpos))
    for f, d in inverse_frames(model, qpos, qvel, fps):
        if f == 0 or f == len(qpos) - 1:
            continue
        force = d.qfrc_inverse[:3]  # free joint: world force, then body-frame torque at the pelvis
        torque = d.xmat[pelvis].reshape(3, 3) @ d.qfrc_inverse[3:6]
        if force[2] <= 0:
            out[f] = np.inf
            continue
        ground = np.array([d.xpos[pelvis, 0], d.xpos[pelvis, 1], 0.0])
        moment = torque + np.cross(d.xpos[pelvis] - ground, force)
        cop = ground[:2] + np.array([-moment[1], moment[0]]) / force[2]
        corners = np.concatenate([d.geom_xpos[g] + (_CORNERS * model.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
                                  for g in geoms])
        out[f] = distance_outside(corners[corners[:, 2] < FLOOR_TOLERANCE, :2], cop)
    return out


def reference_feasibility(model: mujoco.MjModel, refs: ReferenceSet, fps: float) -> list[dict]:
    """Per clip of refs: the largest CoP distance outside the feet (m) and the share of frames beyond OUTSIDE_MARGIN."""
    rows = []
    for s, n in zip(refs.starts, refs.lengths):
        out = cop_outside_support(model, refs.qpos[s : s + n], refs.qvel[s : s + n], fps)
        rows.append({"max_cop_outside_m": float(np.max(out)),
                     "frames_cop_outside": float(np.mean(out > OUTSIDE_MARGIN))})
    return rows
