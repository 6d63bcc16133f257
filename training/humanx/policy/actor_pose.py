"""Places the actor's kinematic (mocap) bodies from captured joint positions.

Joint positions fix where each body is but not its twist, so each body gets
R = S · H: H turns the rest pose to the actor's heading (from the hip line),
S is the shortest rotation taking the heading-turned rest bone to the captured
bone. A body's bone runs from its joint to the child that continues the chain
(the one child, or the unsided spine/neck child at a fork); leaf joints (head,
feet, wrists) and the hands reuse their parent's bone. For a pose that is the
rest pose turned and moved rigidly this gives exactly the rigid rotation.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import axes


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def _swing(d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """Shortest-arc quaternions (w, x, y, z) taking unit vectors d0 to d1, (..., 3) -> (..., 4)."""
    cross = np.cross(d0, d1)
    dot = np.sum(d0 * d1, -1)
    q = np.concatenate([(1.0 + dot)[..., None], cross], -1)
    # Opposite vectors: turn half a circle about any axis perpendicular to d0.
    flip = dot < -1.0 + 1e-9
    if np.any(flip):
        perp = np.cross(d0[flip], np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(perp, axis=-1) < 1e-6
        perp[small] = np.cross(d0[flip][small], np.array([0.0, 1.0, 0.0]))
        q[flip] = np.concatenate([np.zeros((perp.shape[0], 1)), perp], -1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


class ActorPlacer:
    def __init__(self, model: mujoco.MjModel, skeleton: dict) -> None:
        joints = skeleton["joints"]
        names = [j["name"] for j in joints]
        parents = [j["parent"] for j in joints]
        rest = axes.to_mujoco(np.array([j["rest"] for j in joints]))
        bone_from, bone_to = [], []
        for j, name in enumerate(names):
            children = [c for c, p in enumerate(parents) if p == j]
            if len(children) > 1:
                children = [c for c in children if not names[c].startswith(("left_", "right_"))]
            if children:
                bone_from.append(j)
                bone_to.append(children[0])
            else:
                bone_from.append(parents[j])
                bone_to.append(j)
        self.bone_from, self.bone_to = np.array(bone_from), np.array(bone_to)
        d = rest[self.bone_to] - rest[self.bone_from]
        self.rest_dir = d / np.linalg.norm(d, axis=-1, keepdims=True)
        self.left_hip, self.right_hip = names.index("left_hip"), names.index("right_hip")
        bodies = [(j["actor_body"], i) for i, j in enumerate(joints)]
        bodies += [(h["actor_body"], names.index(h["parent"])) for h in skeleton["hands"].values()]
        self.mocap_ids = np.array([model.body_mocapid[model.body(b).id] for b, _ in bodies])
        if np.any(self.mocap_ids < 0):
            raise ValueError("skeleton.json names an actor body that is not a mocap body in the MJCF")
        self.body_joint = np.array([j for _, j in bodies])

    def place(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions (N, 22, 3), MuJoCo frame -> mocap pos (N, B, 3) and quat (N, B, 4) per actor body."""
        joints = np.asarray(joints, np.float64)  # in double, as the page's twin computes (reference sets store float32)
        left = joints[:, self.left_hip] - joints[:, self.right_hip]
        yaw = np.arctan2(-left[:, 0], left[:, 1])  # forward = left x up; rest left is +y, forward +x
        q_head = np.zeros((len(joints), 4))
        q_head[:, 0], q_head[:, 3] = np.cos(yaw / 2), np.sin(yaw / 2)
        c, s = np.cos(yaw), np.sin(yaw)
        d0 = np.stack(
            [c[:, None] * self.rest_dir[:, 0] - s[:, None] * self.rest_dir[:, 1],
             s[:, None] * self.rest_dir[:, 0] + c[:, None] * self.rest_dir[:, 1],
             np.broadcast_to(self.rest_dir[:, 2], (len(joints), len(self.rest_dir)))],
            -1,
        )
        d1 = joints[:, self.bone_to] - joints[:, self.bone_from]
        d1 = d1 / np.maximum(np.linalg.norm(d1, axis=-1, keepdims=True), 1e-9)
        q = _quat_mul(_swing(d0, d1), q_head[:, None, :])
        return joints[:, self.body_joint], q[:, self.body_joint]
