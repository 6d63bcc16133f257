"""The planner's motion representation: both people canonicalised at the reactor's root.

A window (history + future frames of both people, world Y-up) is expressed in
the canonical frame of the reactor's root at the LAST HISTORY FRAME: origin at
its pelvis' ground point (x, 0, z), axes turned by its heading (yaw about +Y),
so that the reactor stands at the origin facing +Z. The paper (C.3) found this
reactor-relative frame much better for interaction than global coordinates.

Per person and frame the features are (names are the `layout()` keys):
  root      (3)   pelvis position in the canonical frame
  local     (63)  the 21 other joints relative to the pelvis (canonical axes)
  local_vel (63)  frame-to-frame difference of `local`
  root_vel  (3)   frame-to-frame difference of `root` (linear velocity, m/frame)
  yaw_rate  (1)   frame-to-frame change of the person's heading (rad/frame)
and per frame, shared by both people:
  field     (36)  binary interaction field: actor key joint i within
                  FIELD_THRESHOLD of reactor key joint j (6x6, row-major)
Differences at the first frame of a sequence are zero. Positions
(root + local) alone determine the motion, so `recover` is exact.

All functions take torch tensors of any float dtype with leading batch dims.
"""

from __future__ import annotations

import math

import torch

from ..body import JOINT_NAMES, KEY_JOINTS
from ..data.clip import ACTOR, REACTOR

J = len(JOINT_NAMES)
FIELD_JOINTS = [JOINT_NAMES.index(n) for n in KEY_JOINTS["interaction_field"]]
FEET = [JOINT_NAMES.index(n) for n in KEY_JOINTS["feet"]]
FIELD_THRESHOLD = 0.3  # metres: two key joints closer than this count as "in interaction"
_L_HIP, _R_HIP = JOINT_NAMES.index("left_hip"), JOINT_NAMES.index("right_hip")
_L_SH, _R_SH = JOINT_NAMES.index("left_shoulder"), JOINT_NAMES.index("right_shoulder")

PERSON_FEATURES = [("root", 3), ("local", 3 * (J - 1)), ("local_vel", 3 * (J - 1)), ("root_vel", 3), ("yaw_rate", 1)]
PERSON_DIM = sum(n for _, n in PERSON_FEATURES)
FIELD_DIM = len(FIELD_JOINTS) ** 2
FEATURE_DIM = 2 * PERSON_DIM + FIELD_DIM


def layout() -> dict[str, list[int]]:
    """Feature name -> [start, stop) in the per-frame vector (the sidecar's feature layout)."""
    out, start = {}, 0
    for person in ("actor", "reactor"):
        for name, n in PERSON_FEATURES:
            out[f"{person}.{name}"] = [start, start + n]
            start += n
    out["field"] = [start, start + FIELD_DIM]
    return out


LAYOUT = layout()
_PERSON_KEY = {ACTOR: "actor", REACTOR: "reactor"}


def heading(pos: torch.Tensor) -> torch.Tensor:
    """(..., 22, 3) joints -> (...) yaw about +Y; 0 faces +Z. From the hips' and shoulders' across vector."""
    across = (pos[..., _L_HIP, :] - pos[..., _R_HIP, :]) + (pos[..., _L_SH, :] - pos[..., _R_SH, :])
    # forward = across x up = (-az, 0, ax); yaw turns +Z toward +X
    return torch.atan2(-across[..., 2], across[..., 0])


def canonical_transform(reactor_pose: torch.Tensor) -> torch.Tensor:
    """(..., 22, 3) reactor pose at the last history frame -> (..., 3) transform (origin x, origin z, yaw)."""
    return torch.stack([reactor_pose[..., 0, 0], reactor_pose[..., 0, 2], heading(reactor_pose)], -1)


def rotate_y(v: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Rotate (..., 3) vectors by yaw about +Y; yaw broadcasts over the leading dims."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack([c * x + s * z, y, -s * x + c * z], -1)


def _expand(tf: torch.Tensor, ndim: int) -> torch.Tensor:
    """(B, 3) -> (B, 1, ..., 1, 3) so it broadcasts over time/person/joint dims."""
    return tf.reshape(tf.shape[:-1] + (1,) * (ndim - tf.ndim) + (3,))


def to_canonical(world: torch.Tensor, tf: torch.Tensor) -> torch.Tensor:
    """World points (B, ..., 3) -> canonical frame of transform tf (B, 3)."""
    t = _expand(tf, world.ndim)
    shifted = world - torch.stack([t[..., 0], torch.zeros_like(t[..., 0]), t[..., 1]], -1)
    return rotate_y(shifted, -t[..., 2])


def to_world(canon: torch.Tensor, tf: torch.Tensor) -> torch.Tensor:
    t = _expand(tf, canon.ndim)
    out = rotate_y(canon, t[..., 2])
    return out + torch.stack([t[..., 0], torch.zeros_like(t[..., 0]), t[..., 1]], -1)


def _diff(x: torch.Tensor) -> torch.Tensor:
    """Difference along time (dim 1), zero at the first frame."""
    return torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], 1)


def interaction_field(canon: torch.Tensor) -> torch.Tensor:
    """(B, T, 2, 22, 3) -> (B, T, 36) binary: actor key joint i near reactor key joint j."""
    a = canon[:, :, ACTOR][:, :, FIELD_JOINTS]
    r = canon[:, :, REACTOR][:, :, FIELD_JOINTS]
    dist = torch.linalg.norm(a[:, :, :, None] - r[:, :, None], dim=-1)
    return (dist < FIELD_THRESHOLD).to(canon.dtype).flatten(2)


DROPPABLE = ("local_vel", "root_vel", "yaw_rate", "field")  # groups an ablation may zero (Tab. 7)


def drop_mask(drop) -> torch.Tensor:
    """(FEATURE_DIM,) 1/0 mask that zeroes the named feature groups (both people's, for per-person ones)."""
    unknown = set(drop) - set(DROPPABLE)
    if unknown:
        raise ValueError(f"cannot drop feature groups {sorted(unknown)}; droppable: {list(DROPPABLE)}")
    mask = torch.ones(FEATURE_DIM)
    for name in drop:
        for key in (["field"] if name == "field" else [f"actor.{name}", f"reactor.{name}"]):
            a, b = LAYOUT[key]
            mask[a:b] = 0.0
    return mask


def encode(world: torch.Tensor, tf: torch.Tensor, drop=()) -> torch.Tensor:
    """World positions (B, T, 2, 22, 3) of one contiguous sequence -> features (B, T, FEATURE_DIM).
    `drop` zeroes feature groups (ablations only): a constant carries no information, so this removes
    them without changing the layout; `recover` reads only root + local and is unaffected."""
    canon = to_canonical(world, tf)
    root = canon[..., 0, :]  # (B, T, 2, 3)
    local = (canon[..., 1:, :] - root[..., None, :]).flatten(-2)  # (B, T, 2, 63)
    yaw = heading(canon)  # (B, T, 2)
    dyaw = _diff(yaw)
    dyaw = torch.remainder(dyaw + math.pi, 2 * math.pi) - math.pi  # wrap through +-pi
    person = torch.cat([root, local, _diff(local), _diff(root), dyaw[..., None]], -1)  # (B, T, 2, PERSON_DIM)
    feats = torch.cat([person[:, :, ACTOR], person[:, :, REACTOR], interaction_field(canon)], -1)
    return feats * drop_mask(drop).to(feats.dtype) if drop else feats


def canonical_positions(feats: torch.Tensor) -> torch.Tensor:
    """Features (B, T, D) -> canonical joint positions (B, T, 2, 22, 3); differentiable (used by the losses)."""
    people = []
    for p in (ACTOR, REACTOR):
        r0, _ = LAYOUT[f"{_PERSON_KEY[p]}.root"]
        l0, l1 = LAYOUT[f"{_PERSON_KEY[p]}.local"]
        root = feats[..., r0 : r0 + 3]
        local = feats[..., l0:l1].unflatten(-1, (J - 1, 3)) + root[..., None, :]
        people.append(torch.cat([root[..., None, :], local], -2))
    return torch.stack(people, 2)


def recover(feats: torch.Tensor, tf: torch.Tensor) -> torch.Tensor:
    """Features (B, T, D) + the window's canonical transform (B, 3) -> world positions (B, T, 2, 22, 3)."""
    return to_world(canonical_positions(feats), tf)


def anchor_reactor(future, history):
    """The reactor's planned frames (F, 2, 22, 3) moved over the floor so that the first continues the
    history (H, 2, 22, 3): at the last history frame plus that frame's step. The denoiser puts a plan's
    first root a centimetre or two off, more often towards the actor than away; re-planned every S frames
    those offsets add up to a walk (in the page a still reactor crept towards a still actor by 1.1 cm per
    plan). The plan's own motion from its first frame on is kept. Same rule as the page's
    Representation.anchorReactor. numpy arrays; returns a new one."""
    out = future.copy()
    step = 2 * history[-1, REACTOR, 0] - history[-2, REACTOR, 0] - future[0, REACTOR, 0]
    out[:, REACTOR, :, 0] += step[0]
    out[:, REACTOR, :, 2] += step[2]
    return out


class Normalizer:
    """Per-feature mean/std over training windows; the binary field is left as is (mean 0, std 1)."""

    STD_FLOOR = 1e-2  # keeps near-constant features (e.g. a joint height) from blowing up

    def __init__(self, mean: torch.Tensor, std: torch.Tensor):
        self.mean, self.std = mean.float(), std.float()

    @classmethod
    def fit(cls, feats: torch.Tensor) -> "Normalizer":
        flat = feats.reshape(-1, feats.shape[-1]).double()
        mean, std = flat.mean(0), flat.std(0).clamp_min(cls.STD_FLOOR)
        f0, f1 = LAYOUT["field"]
        mean[f0:f1], std[f0:f1] = 0.0, 1.0
        return cls(mean, std)

    def __call__(self, feats: torch.Tensor) -> torch.Tensor:
        return (feats - self.mean.to(feats.dtype)) / self.std.to(feats.dtype)

    def inverse(self, z: torch.Tensor) -> torch.Tensor:
        return z * self.std.to(z.dtype) + self.mean.to(z.dtype)

    def state_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std}
