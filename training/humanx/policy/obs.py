"""The observation: heading-frame maths and the vector layout of spec.py, batched over envs.

All inputs are MuJoCo Z-up world quantities. The same functions build the AMP
state from reference motion, so policy and discriminator see one definition.
"""

from __future__ import annotations

import numpy as np

from .spec import PolicySpec


def heading_inverse(root_rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) pelvis rotations -> (N, 3, 3) rotation by minus the pelvis yaw.

    The pelvis' body x axis is the person's forward (Y-up +Z maps to MuJoCo +X).
    """
    fwd = root_rot[..., :, 0]
    yaw = np.arctan2(fwd[..., 1], fwd[..., 0])
    c, s = np.cos(yaw), np.sin(yaw)
    inv = np.zeros(yaw.shape + (3, 3))
    inv[..., 0, 0], inv[..., 0, 1], inv[..., 1, 0], inv[..., 1, 1], inv[..., 2, 2] = c, s, -s, c, 1.0
    return inv


def to_local(points: np.ndarray, origin: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Points (N, ..., 3) relative to origin (N, 3), rotated into the heading frame."""
    n = points.shape[0]
    flat = points.reshape(n, -1, 3) - origin[:, None, :]
    return np.einsum("nij,nmj->nmi", inv, flat).reshape(points.shape)


def rotate_local(vectors: np.ndarray, inv: np.ndarray) -> np.ndarray:
    n = vectors.shape[0]
    return np.einsum("nij,nmj->nmi", inv, vectors.reshape(n, -1, 3)).reshape(vectors.shape)


def self_features(pos: np.ndarray, rot: np.ndarray, vel: np.ndarray, angvel: np.ndarray) -> np.ndarray:
    """Reactor own state (N, self_dim): root height, local body positions, 6D rotations, velocities.

    pos/vel/angvel (N, 22, 3), rot (N, 22, 3, 3), joint 0 the pelvis.
    """
    n = pos.shape[0]
    inv = heading_inverse(rot[:, 0])
    root = pos[:, 0]
    local_rot = np.einsum("nij,nbjk->nbik", inv, rot)
    six = np.concatenate([local_rot[..., :, 0], local_rot[..., :, 1]], axis=-1)  # (N, 22, 6)
    return np.concatenate(
        [
            root[:, 2:3],
            to_local(pos[:, 1:], root, inv).reshape(n, -1),
            six.reshape(n, -1),
            rotate_local(vel, inv).reshape(n, -1),
            rotate_local(angvel, inv).reshape(n, -1),
        ],
        axis=1,
    )


def within_reach(radius: float, root_pos: np.ndarray, actor_plan: np.ndarray, actor_real: np.ndarray):
    """PolicySpec.actor_reach: both actor windows moved over the floor by one vector per env, so that y_real's
    newest key-joint centroid is at most `radius` from the pelvis (root_pos (N, 3)); unchanged within it or at 0."""
    if not radius:
        return actor_plan, actor_real
    d = actor_real[:, -1, :, :2].mean(axis=1) - root_pos[:, :2]
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    move = np.zeros((len(d), 1, 1, 3))
    move[:, 0, 0, :2] = d * (1.0 - radius / np.maximum(dist, radius))
    return actor_plan - move, actor_real - move


def build_obs(
    spec: PolicySpec,
    self_feat: np.ndarray,
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    ref_future: np.ndarray,
    actor_plan: np.ndarray,
    actor_real: np.ndarray,
) -> np.ndarray:
    """(N, obs_dim) float32 in the order of spec.obs_layout.

    ref_future (N, K, 22, 3), actor_plan / actor_real (N, T, n_key, 3), world positions.
    """
    n = self_feat.shape[0]
    inv = heading_inverse(root_rot)
    actor_plan, actor_real = within_reach(spec.actor_reach, root_pos, actor_plan, actor_real)
    parts = [
        self_feat,
        to_local(ref_future, root_pos, inv).reshape(n, -1),
        to_local(actor_plan, root_pos, inv).reshape(n, -1),
        to_local(actor_real, root_pos, inv).reshape(n, -1),
    ]
    obs = np.concatenate(parts, axis=1).astype(np.float32)
    assert obs.shape[1] == spec.obs_dim, (obs.shape, spec.obs_dim)
    return obs
