"""Reference motion for tracking: clips converted once into MuJoCo frames, plus synthetic clips.

A `ReferenceSet` holds, per frame and in MuJoCo Z-up, everything the env needs:
the reactor's qpos/qvel (for resets), its joint positions, body rotations and
velocities (for the imitation reward), the actor's joints (ŷ), and the AMP state.
Clips come in the `Clip` format (Y-up) and are converted only through `axes`.

`synthetic_clips` makes simple two-person references from the body module's FK
(standing with arm motions) for as long as no procedural data set is on disk.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .. import axes
from ..body import make_skeleton
from ..body.skeleton import euler_xyz_to_matrix, forward_kinematics
from ..data.clip import ACTOR, FPS, REACTOR, Clip
from .obs import self_features
from .spec import PolicySpec

_AXES = ("x", "y", "z")


@dataclass
class ReferenceSet:
    starts: np.ndarray  # (C,) first frame of each clip in the arrays below
    lengths: np.ndarray  # (C,)
    qpos: np.ndarray  # (F, nq) reactor generalised positions (mocap actor has none)
    qvel: np.ndarray  # (F, nv)
    pos: np.ndarray  # (F, 22, 3) reactor joint positions
    rot: np.ndarray  # (F, 22, 3, 3) reactor body rotations
    vel: np.ndarray  # (F, 22, 3)
    angvel: np.ndarray  # (F, 22, 3)
    actor: np.ndarray  # (F, 22, 3) actor joint positions (the planned ŷ)
    feat: np.ndarray  # (F, self_dim) reactor own-state features (AMP state)
    # (F, len(ref_offsets), 22, 3): the joints ahead that the tracker observes at each frame, where they are not the
    # clip's own frames ahead (a page stream, whose plans are replaced before they end: streams.stream_window)
    window: np.ndarray | None = None
    # (F, 22, 3): the reactor joints that the tracker observes, where they are not the ones it tracks and is rewarded
    # for: make-way clips (train.py), whose recorded reactor steps out of a walking actor's way while the observed
    # plan, the page planner's for that actor, barely moves. The teacher shows the student how to make way unasked.
    observed: np.ndarray | None = None
    # (F, nq): the observed reactor's generalised positions, beside `observed`: its hinge angles are the PD targets the
    # actions are residuals on (TrackingEnv.step), as the page's are the plan's. Float32: read, never a reset state.
    observed_qpos: np.ndarray | None = None
    # (C,): each clip's episodes begin within its first so many frames, where not anywhere in it: a make-way clip's
    # before its cue, or most of them would begin with the actor already past and nothing to make way for.
    begin_within: np.ndarray | None = None

    @property
    def clips(self) -> int:
        return len(self.starts)

    def observes_other(self, clips: np.ndarray) -> np.ndarray:
        """(len(clips),) bool: whether the tracker observes other joints than it tracks in each of these clips."""
        if self.observed is None:
            return np.zeros(len(clips), bool)
        return np.array([not np.array_equal(self.observed[s : s + n], self.pos[s : s + n])
                         for s, n in zip(self.starts[clips], self.lengths[clips])])

    def begin_spans(self, clips: np.ndarray) -> np.ndarray:
        """(len(clips),) the number of frames of each clip that an episode may begin at."""
        span = self.lengths[clips] - 1
        return span if self.begin_within is None else np.minimum(span, self.begin_within[clips])

    def amp_transitions(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n random (s_t, s_t+1) reference pairs, (n, 2 * self_dim)."""
        c = rng.integers(0, self.clips, n)
        t = self.starts[c] + rng.integers(0, self.lengths[c] - 1)
        return np.concatenate([self.feat[t], self.feat[t + 1]], axis=1)


def qpos_from_clip(model: mujoco.MjModel, spec: PolicySpec, clip: Clip) -> np.ndarray:
    """Reactor qpos (T, nq) from a clip's Y-up root pose and hinge angles, retargeted to the sim body.

    The sim body has one height; a clip's reactor may be taller or shorter. The
    hinge angles carry over unchanged and the pelvis height scales with the
    height ratio, so the feet stay on the floor; the horizontal root path is
    kept, so the spacing to the actor (what the interaction is about) is too.
    """
    if clip.angles is None or clip.root_pos is None or clip.root_rot is None:
        raise ValueError(f"clip '{clip.kind}' has no joint angles; the tracking policy needs angles/root_pos/root_rot")
    t = clip.frames
    qpos = np.zeros((t, model.nq))
    root = model.joint("root")
    root_pos = clip.root_pos[:, REACTOR].astype(np.float64) * np.array([1.0, spec.height / clip.heights[REACTOR], 1.0])
    qpos[:, root.qposadr[0] : root.qposadr[0] + 3] = axes.to_mujoco(root_pos)
    quat_xyzw = Rotation.from_matrix(clip.root_rot[:, REACTOR].astype(np.float64)).as_quat()
    qpos[:, root.qposadr[0] + 3 : root.qposadr[0] + 7] = axes.quat_to_mujoco(quat_xyzw[:, [3, 0, 1, 2]])
    for j, name in enumerate(spec.joint_names[1:], start=1):
        for a, ax in enumerate(_AXES):
            qpos[:, model.joint(f"{name}_{ax}").qposadr[0]] = clip.angles[:, REACTOR, j, a]
    return qpos


def qpos_from_page(model: mujoco.MjModel, dofs: list[str], frames: np.ndarray) -> np.ndarray:
    """Reactor qpos (T, nq) from the page's reference frames (T, 7 + len(dofs)): Y-up root position, root quaternion
    (w, x, y, z) and hinge angles in `dofs` order, as the physics worker is sent them (src/core/protocol.ts
    `reference`; bench/record-stream.mjs records them with skeleton.json's dofs)."""
    frames = np.asarray(frames, np.float64).reshape(-1, 7 + len(dofs))
    qpos = np.zeros((len(frames), model.nq))
    root = model.joint("root").qposadr[0]
    qpos[:, root : root + 3] = axes.to_mujoco(frames[:, :3])
    qpos[:, root + 3 : root + 7] = axes.quat_to_mujoco(frames[:, 3:7])
    qpos[:, [model.joint(n).qposadr[0] for n in dofs]] = frames[:, 7:]
    return qpos


def qvel_from_qpos(model: mujoco.MjModel, qpos: np.ndarray, dt: float) -> np.ndarray:
    """(T, nv): each frame's velocity towards the next (mj_differentiatePos), the last frame's repeated."""
    qvel = np.zeros((len(qpos), model.nv))
    for t in range(len(qpos) - 1):
        mujoco.mj_differentiatePos(model, qvel[t], dt, qpos[t], qpos[t + 1])
    qvel[-1] = qvel[-2]
    return qvel


def _angular_velocity(rot: np.ndarray, dt: float) -> np.ndarray:
    """World angular velocity (T, B, 3) of rotations (T, B, 3, 3) by central differences."""
    nxt = np.concatenate([rot[1:], rot[-1:]])
    prv = np.concatenate([rot[:1], rot[:-1]])
    span = np.full(len(rot), 2.0 * dt)
    span[0] = span[-1] = dt
    d = np.einsum("tbij,tbkj->tbik", nxt, prv)
    return Rotation.from_matrix(d.reshape(-1, 3, 3)).as_rotvec().reshape(rot.shape[:-1]) / span[:, None, None]


def build_reference_set(model: mujoco.MjModel, spec: PolicySpec, clips: list[Clip],
                        qpos: list[np.ndarray | None] | None = None,
                        observed: list[Clip | None] | None = None,
                        begin_within: list[int | None] | None = None) -> ReferenceSet:
    """qpos: the reactor's qpos per clip where it is already on the sim body (e.g. a stream recorded in
    the page); otherwise (None) it comes from the clip's angles (qpos_from_clip). The actor always from the clip.
    observed: per clip, None or a clip of as many frames whose reactor the tracker observes instead (the set's
    `observed`; None for all: no such array). begin_within: per clip, None or the frames (≥ 1) its episodes begin
    within (the set's `begin_within`)."""
    if not clips:
        raise ValueError("no clips to build a reference set from")
    if qpos is not None and (len(qpos) != len(clips) or any(q is not None and len(q) != c.frames for q, c in zip(qpos, clips))):
        raise ValueError("build_reference_set: one qpos array per clip, as many frames as the clip")
    if observed is not None and (len(observed) != len(clips)
                                 or any(o is not None and o.frames != c.frames for o, c in zip(observed, clips))):
        raise ValueError("build_reference_set: one observed clip (or None) per clip, as many frames as the clip")
    if begin_within is not None and (len(begin_within) != len(clips) or any(b is not None and b < 1 for b in begin_within)):
        raise ValueError("build_reference_set: one begin_within (None or ≥ 1 frames) per clip")
    data = mujoco.MjData(model)
    body_ids = [model.body(n).id for n in spec.joint_names]
    dt = 1.0 / spec.fps
    lengths = np.array([c.frames for c in clips])
    if lengths.min() < 2:
        raise ValueError(f"clip '{clips[int(lengths.argmin())].kind}' has {lengths.min()} frame(s); tracking needs at least 2")
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    # Filled in place, clip by clip: a training set is ~500k frames, and lists of per-clip parts
    # concatenated at the end held it three times over (9.7 GB peak). qpos/qvel stay float64 (they are
    # the simulator's reset state); what is only read for observations and rewards is float32.
    f, nb = int(lengths.sum()), len(body_ids)
    out = {"qpos": np.empty((f, model.nq)), "qvel": np.empty((f, model.nv)),
           "pos": np.empty((f, nb, 3), np.float32), "rot": np.empty((f, nb, 3, 3), np.float32),
           "vel": np.empty((f, nb, 3), np.float32), "angvel": np.empty((f, nb, 3), np.float32),
           "actor": np.empty((f, nb, 3), np.float32), "feat": np.empty((f, spec.self_dim), np.float32)}
    seen = None if observed is None or all(o is None for o in observed) else np.empty((f, nb, 3), np.float32)
    seen_qpos = None if seen is None else np.empty((f, model.nq), np.float32)

    def joints(qpos_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reactor's joints and body rotations as the sim body holds them (the clip's when the heights match)."""
        pos, rot = np.empty((len(qpos_c), nb, 3)), np.empty((len(qpos_c), nb, 3, 3))
        for t in range(len(qpos_c)):
            data.qpos[:] = qpos_c[t]
            mujoco.mj_kinematics(model, data)
            pos[t], rot[t] = data.xpos[body_ids], data.xmat[body_ids].reshape(-1, 3, 3)
        return pos, rot

    for c, clip in enumerate(clips):
        qpos_c = qpos_from_clip(model, spec, clip) if qpos is None or qpos[c] is None else qpos[c]
        pos, rot = joints(qpos_c)
        if seen is not None:
            o = observed[c]
            o_qpos = qpos_c if o is None else qpos_from_clip(model, spec, o)
            seen[starts[c] : starts[c] + clip.frames] = pos if o is None else joints(o_qpos)[0]
            seen_qpos[starts[c] : starts[c] + clip.frames] = o_qpos
        qvel = qvel_from_qpos(model, qpos_c, dt)
        vel, angvel = np.gradient(pos, dt, axis=0), _angular_velocity(rot, dt)
        rows = slice(starts[c], starts[c] + clip.frames)
        for k, v in (("qpos", qpos_c), ("qvel", qvel), ("pos", pos), ("rot", rot), ("vel", vel), ("angvel", angvel),
                     ("actor", axes.to_mujoco(clip.positions[:, ACTOR])),
                     ("feat", self_features(pos, rot, vel, angvel))):
            out[k][rows] = v
    within = None if begin_within is None or all(b is None for b in begin_within) else np.array(
        [n - 1 if b is None else b for b, n in zip(begin_within, lengths)])
    return ReferenceSet(starts, lengths, **out, observed=seen, observed_qpos=seen_qpos, begin_within=within)


def synthetic_clips(n: int, frames: int, seed: int = 0, height: float = 1.70, motion: float = 1.0) -> list[Clip]:
    """Two people standing 1.2-1.6 m apart, face to face; the reactor sways its arms and trunk.

    motion scales the arm/trunk amplitude (0: both stand still in the standing pose).
    A stand-in for the procedural data set, honest about being synthetic (source="synthetic").
    """
    skel = make_skeleton(height)
    rng = np.random.default_rng(seed)
    tt = np.arange(frames) / FPS
    clips = []
    for _ in range(n):
        yaw = rng.uniform(-np.pi, np.pi)
        gap = rng.uniform(1.2, 1.6)
        angles = np.broadcast_to(skel.default_pose, (frames, 2, len(skel.names), 3)).copy()
        for person, (amp, freq) in enumerate([(0.6, rng.uniform(0.3, 0.6)), (motion * 0.8, rng.uniform(0.3, 0.6))]):
            wave = amp * np.sin(2 * np.pi * freq * tt + rng.uniform(0, 2 * np.pi))
            for side, sign in (("left", 1.0), ("right", -1.0)):
                angles[:, person, skel.index(f"{side}_shoulder"), 2] += sign * np.maximum(wave, 0.0)
                angles[:, person, skel.index(f"{side}_elbow"), 1] -= sign * 0.5 * np.abs(wave)
            angles[:, person, skel.index("spine2"), 1] += 0.3 * amp * np.sin(2 * np.pi * 0.5 * freq * tt)
        angles[..., 0, :] = 0.0
        pelvis = skel.rest[0]
        fwd = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
        root_pos = np.stack([pelvis + gap * fwd * np.array([1, 0, 1]), pelvis * np.array([0, 1, 0])])
        root_pos = np.broadcast_to(root_pos, (frames, 2, 3)).astype(np.float64)
        yaws = np.array([yaw + np.pi, yaw])  # the actor faces the reactor
        root_rot = np.broadcast_to(
            euler_xyz_to_matrix(np.stack([np.zeros(2), yaws, np.zeros(2)], -1)), (frames, 2, 3, 3)
        ).copy()
        pos, _ = forward_kinematics(skel, root_pos, root_rot, angles)
        clips.append(
            Clip(
                positions=pos.astype(np.float32),
                texts=[],
                kind="synthetic_stand",
                source="synthetic",
                heights=(height, height),
                angles=angles.astype(np.float32),
                root_pos=root_pos.astype(np.float32),
                root_rot=root_rot.astype(np.float32),
            )
        )
    return clips
