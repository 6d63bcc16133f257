"""Batched CPU tracking environment: N `MjData` of one two-person `MjModel`.

Each env tracks a reference clip with the articulated reactor while the actor's
mocap bodies follow y_real. One control step (30 Hz) = `spec.substeps` physics
steps under constant PD targets (and constant root-assist wrench). Plain
per-env `mj_step(nstep=...)` loops: on one core `mujoco.rollout` has nothing to
parallelise and needs the controls up front, which a policy cannot give.

Domain randomisation (B.2): y_real = ŷ + Gaussian capture noise, and a fraction
of episodes take y_real from another clip (a gross capture error, w > 0).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from . import rewards as R
from .actor_pose import ActorPlacer
from .obs import build_obs, heading_inverse, self_features, to_local
from .reference import ReferenceSet
from .spec import FALL_HEAD_FRAC, PolicySpec

# columns of TrackingEnv.walk_in: the step the walk begins, its speed (m/s), the gap it stops short (m), how many steps
# it holds there, its target (x, y: where the pelvis stood when it began) and the step it arrived (-1: not yet)
WALK_BEGIN, WALK_SPEED, WALK_GAP, WALK_HOLD, WALK_TARGET, WALK_ARRIVED, WALK_COLUMNS = 0, 1, 2, 3, slice(4, 6), 6, 7


@dataclass
class EnvConfig:
    num_envs: int = 16
    episode_frames: int = 300  # 10 s at 30 Hz; also ends at the end of a clip
    # Root assist: a capped spring-damper wrench on the pelvis toward the reference root, scaled
    # by `assist` (the curriculum anneals it to 0; the shipped policy runs without it).
    assist: float = 1.0
    assist_kp: float = 2000.0  # N/m
    assist_kd: float = 200.0  # N s/m
    assist_max_force: float = 400.0  # N, about 2/3 of body weight
    assist_rot_kp: float = 400.0  # N m/rad
    assist_rot_kd: float = 40.0  # N m s/rad
    assist_max_torque: float = 150.0  # N m
    actor_noise: float = 0.01  # m, std of the capture noise added to y_real
    mismatch_prob: float = 0.1  # share of episodes whose y_real comes from another clip
    fall_head_frac: float = FALL_HEAD_FRAC
    max_root_dist: float = 0.5  # m, pelvis to reference pelvis (not checked in mismatch episodes)
    # False: w = 0 always, i.e. plain PHC imitation (Tab. 8's "PHC" row: no actor-aware terms).
    actor_aware: bool = True
    # False (evaluation): a done env is not reset; it holds its clip's last frame (or lies where it fell), and the
    # caller reads the outcome. Training keeps True.
    auto_reset: bool = True
    # False: the actor's mocap geoms collide with nothing, as in the paper's evaluation (where IV would otherwise
    # be about 0 by construction). Training with them on teaches recoveries from shoves that evaluation never gives.
    actor_collisions: bool = True
    # A share of training episodes starts with the body displaced from its reference: moved over the floor by up to
    # `start_offset` m and turned by up to `start_yaw` rad about its pelvis. Started on the reference, a student never
    # learns to step back to a still one, and in the page a body 0.2 m off a standing reference walked off and fell.
    start_offset_prob: float = 0.0
    start_offset: float = 0.0  # m
    start_yaw: float = 0.0  # rad
    # A share of training episodes starts with the body sliding over the floor at up to `start_push` m/s (the whole
    # body, as after a shove): in the page a body that set off at 0.3-0.4 m/s beside a still plan ran on and fell.
    start_push_prob: float = 0.0
    start_push: float = 0.0  # m/s
    # A share of training episodes in which the captured actor walks into the reactor: from a random moment of the
    # episode's first `walk_in_within` s, y_real (and ŷ with it: the page's planner sees the actor it plans for) glides
    # over the floor at up to `walk_in_speed` m/s toward where the body's pelvis stood then, stops `walk_in_gap` m short
    # (pelvis to pelvis; drawn up to it), holds 0.5-3 s and glides back. The page's gate walks the actor into the
    # reactor to a hug's distance, and a student trained only on the data's pairs (none but hugs come within 0.4 m)
    # fell there or leaned on the actor and fell when it left (docs/policy/README.md, session 36).
    walk_in_prob: float = 0.0
    walk_in_speed: float = 1.0  # m/s
    walk_in_gap: float = 0.3  # m
    walk_in_within: float = 5.0  # s
    seed: int = 0


def not_past(shift: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The leash's shift (..., 2), shortened so that it moves the reference no further along it than the body is
    (`offset`: body minus reference, (..., 2)). When the plan itself comes to the body (the page's planner follows a
    displaced body), the shift goes instead of carrying the reference past the body. Twin of simulation.ts notPast."""
    n2 = np.sum(shift * shift, axis=-1, keepdims=True)
    k = np.clip(np.sum(offset * shift, axis=-1, keepdims=True) / np.maximum(n2, 1e-24), 0.0, 1.0)
    return shift * k


def disable_actor_collisions(model: mujoco.MjModel) -> int:
    """Make the actor's kinematic (mocap) geoms collide with nothing; returns how many geoms that is."""
    actor = model.body_mocapid[model.geom_bodyid] >= 0
    model.geom_contype[actor] = 0
    model.geom_conaffinity[actor] = 0
    return int(actor.sum())


class TrackingEnv:
    def __init__(
        self,
        spec: PolicySpec,
        refs: ReferenceSet,
        cfg: EnvConfig,
        amp_reward: Callable[[np.ndarray], np.ndarray] | None = None,
        model: mujoco.MjModel | None = None,
    ) -> None:
        """`model`: another env's MjModel to simulate on (its collision settings shared); default: spec's XML."""
        self.spec, self.refs, self.cfg = spec, refs, cfg
        self.amp_reward = amp_reward
        self.model = model if model is not None else mujoco.MjModel.from_xml_path(spec.xml_path)
        if model is None and not cfg.actor_collisions:
            disable_actor_collisions(self.model)
        skeleton = json.loads(Path(spec.skeleton_path).read_text())
        self.placer = ActorPlacer(self.model, skeleton)
        self.datas = [mujoco.MjData(self.model) for _ in range(cfg.num_envs)]
        self.rng = np.random.default_rng(cfg.seed)
        m = self.model
        self.body_ids = np.array([m.body(n).id for n in spec.joint_names])
        self.pelvis = self.body_ids[0]
        self.head = spec.joint_names.index("head")
        self.key = np.array([spec.joint_names.index(n) for n in spec.actor_key_joints])
        self.leash_anchor = np.array([spec.joint_names.index(n) for n in spec.ref_leash_anchor])
        self.act_qpos = m.jnt_qposadr[m.actuator_trnid[:, 0]]  # qpos address of each actuator's hinge
        self.default_ground = self._default_ground()

        n, a = cfg.num_envs, spec.actor_window
        self.clip = np.zeros(n, dtype=int)
        self.frame = np.zeros(n, dtype=int)  # absolute frame index into refs
        self.steps = np.zeros(n, dtype=int)
        self.mismatch = np.full(n, -1)  # absolute frame of the mismatched source at the start, or -1
        self.start = np.zeros(n, dtype=int)
        self.real_hist = np.zeros((n, a, len(spec.joint_names), 3))  # y_real, oldest first
        self.feat = np.zeros((n, spec.self_dim))
        self.ref_shift = np.zeros((n, 2))  # the tracked reference's move over the floor (spec.ref_leash)
        # the observed one's, where the set observes other joints than it tracks (ReferenceSet.observed); the policy
        # is leashed to what it observes, as in the page, and the teachers to what they track
        self.obs_shift = np.zeros((n, 2))
        # walk-in episodes (EnvConfig.walk_in_prob): per env the WALK_* columns, all -1 for other episodes; the
        # actor's glide over the floor so far, per frame of the actor window
        self.walk_in = np.full((n, WALK_COLUMNS), -1.0)
        self.actor_shift = np.zeros((n, a, 2))
        self.transitions: list[np.ndarray] = []  # (s, s') pairs for the AMP discriminator
        self.last_terms: dict[str, float] = {}
        self.reset(np.arange(n))

    # --- reference lookups -------------------------------------------------
    def _clip_frame(self, env: np.ndarray, offset: np.ndarray | int) -> np.ndarray:
        """Absolute frame `offset` frames from each env's current one, clamped to its clip."""
        s, ln = self.refs.starts[self.clip[env]], self.refs.lengths[self.clip[env]]
        return np.clip(self.frame[env] + offset, s, s + ln - 1)

    def _real_actor(self, env: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """y_real at absolute frames (len(env),): the clip's actor + noise, or a mismatched clip's."""
        src = frames.copy()
        mm = self.mismatch[env] >= 0
        if np.any(mm):
            e = env[mm]
            c2 = self._source_clip(self.mismatch[e])
            s2, l2 = self.refs.starts[c2], self.refs.lengths[c2]
            src[mm] = s2 + (self.mismatch[e] - s2 + frames[mm] - self.start[e]) % l2
        noise = self.rng.normal(0.0, self.cfg.actor_noise, (len(env),) + self.refs.actor.shape[1:])
        out = self.refs.actor[src] + noise
        out[..., :2] += self.actor_shift[env, -1][:, None]
        return out

    def _walk_in_step(self, frames: np.ndarray) -> None:
        """One control step of the walk-in episodes' glide: the newest shift of the actor window, for `frames`."""
        w, dt = self.walk_in, 1.0 / self.spec.fps
        shift = self.actor_shift[:, -1].copy()
        for i in np.flatnonzero(w[:, WALK_BEGIN] >= 0):
            if self.steps[i] < w[i, WALK_BEGIN]:
                continue
            if w[i, WALK_ARRIVED] < 0 and self.steps[i] == w[i, WALK_BEGIN]:
                w[i, WALK_TARGET] = self.datas[i].xpos[self.pelvis, :2]
            pelvis = self.refs.actor[frames[i], 0, :2] + shift[i]
            if w[i, WALK_ARRIVED] < 0:  # toward the target, stopping `gap` short of it
                d = w[i, WALK_TARGET] - pelvis
                n = np.linalg.norm(d)
                go = min(w[i, WALK_SPEED] * dt, max(n - w[i, WALK_GAP], 0.0))
                shift[i] += d / max(n, 1e-9) * go
                if n - go <= w[i, WALK_GAP] + 1e-6:
                    w[i, WALK_ARRIVED] = self.steps[i]
            elif self.steps[i] >= w[i, WALK_ARRIVED] + w[i, WALK_HOLD]:  # back along the way it came
                n = np.linalg.norm(shift[i])
                shift[i] *= max(0.0, 1.0 - w[i, WALK_SPEED] * dt / max(n, 1e-9))
        self.actor_shift = np.concatenate([self.actor_shift[:, 1:], shift[:, None]], 1)

    def _planned_actor(self, past: np.ndarray) -> np.ndarray:
        """ŷ over the actor window (`past`: (N, a) absolute frames): the clip's actor, gliding as y_real in walk-ins."""
        plan = self.refs.actor[past]
        if np.any(self.walk_in[:, WALK_BEGIN] >= 0):
            plan = plan.copy()
            plan[..., :2] += self.actor_shift[:, :, None]
        return plan

    def _source_clip(self, frames: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.refs.starts, frames, side="right") - 1

    def _default_ground(self) -> np.ndarray:
        """x̄: the standing pose's joints relative to the pelvis ground point, heading frame."""
        d = mujoco.MjData(self.model)
        d.qpos[self.act_qpos] = self.spec.default_target
        mujoco.mj_kinematics(self.model, d)
        pos, rot = d.xpos[self.body_ids][None], d.xmat[self.body_ids].reshape(1, -1, 3, 3)
        return self._ground_local(pos, rot)[0]

    @staticmethod
    def _ground_local(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        origin = pos[:, 0] * np.array([1.0, 1.0, 0.0])
        return to_local(pos, origin, heading_inverse(rot[:, 0]))

    # --- state ---------------------------------------------------------------
    def _gather(self) -> dict[str, np.ndarray]:
        n, b = self.cfg.num_envs, len(self.body_ids)
        pos, rot, cvel = np.empty((n, b, 3)), np.empty((n, b, 9)), np.empty((n, b, 6))
        com = np.empty((n, 3))
        torque, speed = np.empty((n, self.model.nu)), np.empty((n, self.model.nu))
        for i, d in enumerate(self.datas):
            pos[i], rot[i], cvel[i] = d.xpos[self.body_ids], d.xmat[self.body_ids], d.cvel[self.body_ids]
            com[i] = d.subtree_com[self.pelvis]
            torque[i], speed[i] = d.actuator_force, d.actuator_velocity
        angvel = cvel[..., :3]
        # cvel is the spatial velocity at the tree's centre of mass; move it to each body origin.
        vel = cvel[..., 3:] + np.cross(angvel, pos - com[:, None, :])
        return {"pos": pos, "rot": rot.reshape(n, b, 3, 3), "vel": vel, "angvel": angvel, "torque": torque, "speed": speed}

    def _set_actor(self, env: np.ndarray, joints: np.ndarray) -> None:
        mpos, mquat = self.placer.place(joints)
        for k, i in enumerate(env):
            self.datas[i].mocap_pos[self.placer.mocap_ids] = mpos[k]
            self.datas[i].mocap_quat[self.placer.mocap_ids] = mquat[k]

    def reset(self, env: np.ndarray) -> None:
        refs, cfg = self.refs, self.cfg
        if len(env) == 0:
            return
        self.clip[env] = self.rng.integers(0, refs.clips, len(env))
        s, span = refs.starts[self.clip[env]], refs.begin_spans(self.clip[env])
        self.frame[env] = s + (self.rng.random(len(env)) * span).astype(int)
        self.start[env] = self.frame[env]
        self.steps[env] = 0
        # A make-way clip's reactor steps out of its own actor's way: with another's actor, or one gliding in as well,
        # it would be taught to step aside for no one.
        own = ~refs.observes_other(self.clip[env])
        mm = (self.rng.random(len(env)) < cfg.mismatch_prob) & own
        other = self.rng.integers(0, refs.clips, len(env))
        if refs.clips > 1:  # a different clip where there is one; else the same clip, shifted in time
            other = np.where(other == self.clip[env], (other + 1) % refs.clips, other)
        frames = refs.starts[other] + (self.rng.random(len(env)) * refs.lengths[other]).astype(int)
        self.mismatch[env] = np.where(mm, frames, -1)
        shift = np.zeros((len(env), 3))
        if cfg.start_offset_prob > 0:  # drawn only then: configs without it keep their random streams
            moved = self.rng.random(len(env)) < cfg.start_offset_prob
            k, ang = int(moved.sum()), self.rng.uniform(-np.pi, np.pi, int(moved.sum()))
            r = cfg.start_offset * np.sqrt(self.rng.random(k))  # uniform over the disc
            shift[moved] = np.stack([r * np.cos(ang), r * np.sin(ang), self.rng.uniform(-1, 1, k) * cfg.start_yaw], 1)
        push = None
        if cfg.start_push_prob > 0:  # drawn only then, as above
            pushed = self.rng.random(len(env)) < cfg.start_push_prob
            k, ang = int(pushed.sum()), self.rng.uniform(-np.pi, np.pi, int(pushed.sum()))
            v = cfg.start_push * self.rng.random(k)
            push = np.zeros((len(env), 2))
            push[pushed] = np.stack([v * np.cos(ang), v * np.sin(ang)], 1)
        self.walk_in[env] = -1.0
        if cfg.walk_in_prob > 0:  # drawn only then, as above
            walks = env[(self.rng.random(len(env)) < cfg.walk_in_prob) & own]
            k, fps = len(walks), self.spec.fps
            self.walk_in[walks, WALK_BEGIN] = self.rng.integers(0, max(1, int(cfg.walk_in_within * fps)), k)
            self.walk_in[walks, WALK_SPEED] = cfg.walk_in_speed * self.rng.uniform(0.5, 1.0, k)
            self.walk_in[walks, WALK_GAP] = cfg.walk_in_gap * self.rng.random(k)
            self.walk_in[walks, WALK_HOLD] = self.rng.uniform(0.5, 3.0, k) * fps
            self.mismatch[walks] = -1
        self._begin(env, shift, push)

    def set_references(self, refs: ReferenceSet) -> None:
        """Track another reference set from now on; every episode restarts."""
        self.refs = refs
        self.transitions = []
        self.reset(np.arange(self.cfg.num_envs))

    def start_at(self, clips: np.ndarray, shift: np.ndarray | None = None, frames: np.ndarray | None = None,
                 push: np.ndarray | None = None) -> None:
        """Evaluation: env i restarts at the first frame of clip clips[i] (or `frames`[i] frames into it), y_real
        from that clip (no mismatch); `shift` (N, 3): each body moved from its reference by (dx, dy) m over the
        floor and turned by dyaw rad; `push` (N, 2): m/s added to its ground velocity."""
        clips = np.asarray(clips, dtype=int)
        if clips.shape != (self.cfg.num_envs,) or clips.min() < 0 or clips.max() >= self.refs.clips:
            raise ValueError(f"start_at: need one clip index in [0, {self.refs.clips}) per env ({self.cfg.num_envs})")
        into = np.zeros_like(clips) if frames is None else np.asarray(frames, dtype=int)
        if into.shape != clips.shape or (into < 0).any() or (into >= self.refs.lengths[clips]).any():
            raise ValueError("start_at: need one frame inside its clip per env")
        env = np.arange(self.cfg.num_envs)
        self.clip[env] = clips
        self.frame[env] = self.start[env] = self.refs.starts[clips] + into
        self.steps[env] = 0
        self.mismatch[env] = -1
        self.walk_in[env] = -1.0
        self._begin(env, shift, push)

    def _begin(self, env: np.ndarray, shift: np.ndarray | None = None, push: np.ndarray | None = None) -> None:
        """Put envs at their chosen clip/frame: the reference state (moved by `shift`, (len(env), 3): dx, dy, dyaw;
        `push` (len(env), 2): m/s added to the body's ground velocity), y_real history, features."""
        refs, a = self.refs, self.spec.actor_window
        self.actor_shift[env] = 0.0
        for k in range(a):
            self.real_hist[env, k] = self._real_actor(env, self._clip_frame(env, k - a + 1))
        for k, i in enumerate(env):
            d = self.datas[i]
            mujoco.mj_resetData(self.model, d)
            d.qpos[:] = refs.qpos[self.frame[i]]
            d.qvel[:] = refs.qvel[self.frame[i]]
            if shift is not None and np.any(shift[k]):
                turn = Rotation.from_rotvec([0.0, 0.0, shift[k, 2]])
                d.qpos[:2] += shift[k, :2]
                d.qpos[3:7] = (turn * Rotation.from_quat(d.qpos[[4, 5, 6, 3]])).as_quat()[[3, 0, 1, 2]]
                d.qvel[:3] = turn.apply(d.qvel[:3])  # the free joint's linear velocity is in the world frame
            if push is not None:
                d.qvel[:2] += push[k]
        self._set_actor(env, self.real_hist[env, -1])
        for i in env:
            mujoco.mj_forward(self.model, self.datas[i])
        st = self._gather()
        self.feat[env] = self_features(st["pos"][env], st["rot"][env], st["vel"][env], st["angvel"][env])
        self.ref_shift[env] = self.obs_shift[env] = 0.0
        self._leash(env, st["pos"][env], dt=0.0)

    def pd_base(self, qpos: np.ndarray) -> np.ndarray:
        """(N, nu) spec.pd_base of reference generalised positions `qpos` (F, nq) at each env's next frames."""
        env = np.arange(self.cfg.num_envs)
        q_next, q_after = (qpos[self._clip_frame(env, k)][:, self.act_qpos] for k in (1, 2))
        return self.spec.pd_base(q_next, q_after)

    def tracked_base_offset(self) -> np.ndarray:
        """(N, nu) actions that move the PD targets from the observed reference's (on which actions are residuals)
        to the tracked one's: a teacher's actions are residuals on what it tracks. Zero where the two are one."""
        if self.refs.observed_qpos is None:
            return np.zeros((self.cfg.num_envs, self.model.nu))
        return (self.pd_base(self.refs.qpos) - self.pd_base(self.refs.observed_qpos)) / self.spec.action_scale

    def _anchor(self, pos: np.ndarray) -> np.ndarray:
        """(..., 2): the ground point the leash measures in poses (..., J, 3), spec.ref_leash_anchor's mean."""
        return pos[..., self.leash_anchor, :2].mean(-2)

    def _leash(self, env: np.ndarray, pos: np.ndarray, dt: float) -> None:
        """spec.ref_leash, for the tracked reference (ref_shift) and, where it differs, the observed (obs_shift)."""
        if not self.spec.ref_leash:
            return
        f = self.frame[env]
        self.ref_shift[env] = self._leashed(self.ref_shift[env], pos, self.refs.pos[f], dt)
        if self.refs.observed is not None:
            self.obs_shift[env] = self._leashed(self.obs_shift[env], pos, self.refs.observed[f], dt)

    def _leashed(self, s: np.ndarray, pos: np.ndarray, ref: np.ndarray, dt: float) -> np.ndarray:
        """The leash's shift s (n, 2) after dt: it shrinks by ref_leash_return·dt and to no further than the body
        (`not_past`), then is dragged until the body's anchor (`pos`: its joints) is within ref_leash of the
        reference's (`ref`: its joints, moved by it). Twin of the physics worker's leashReference."""
        n = np.linalg.norm(s, axis=-1, keepdims=True)
        s = s * np.maximum(0.0, 1.0 - self.spec.ref_leash_return * dt / np.maximum(n, 1e-12))
        e = self._anchor(pos) - self._anchor(ref)
        s = not_past(s, e)
        e = e - s
        n = np.linalg.norm(e, axis=-1, keepdims=True)
        return s + e * np.maximum(0.0, 1.0 - self.spec.ref_leash / np.maximum(n, 1e-12))

    def observe(self) -> np.ndarray:
        env = np.arange(self.cfg.num_envs)
        pos = np.stack([d.xpos[self.pelvis] for d in self.datas])
        rot = np.stack([d.xmat[self.pelvis].reshape(3, 3) for d in self.datas])
        a = self.spec.actor_window
        fut = np.stack([self._clip_frame(env, o) for o in self.spec.ref_offsets], 1)
        past = np.stack([self._clip_frame(env, o) for o in range(-a + 1, 1)], 1)
        plan = self._planned_actor(past)[:, :, self.key]
        real = self.real_hist[:, :, self.key]
        seen = self.refs.pos if self.refs.observed is None else self.refs.observed
        ref = seen[fut] if self.refs.window is None else self.refs.window[self.frame[env]]
        if self.spec.ref_leash:
            ref = ref.copy()
            # (n, 1, 2), each frame ahead its own share of it
            s = (self.ref_shift if self.refs.observed is None else self.obs_shift)[:, None]
            body = self._anchor(np.stack([d.xpos[self.body_ids] for d in self.datas]))
            ref[..., :2] += not_past(s, body[:, None] - self._anchor(ref))[:, :, None]
        return build_obs(self.spec, self.feat, pos, rot, ref, plan, real)

    def _assist(self, st: dict, target: np.ndarray) -> np.ndarray:
        """(N, 6) world wrench on the pelvis toward the reference root qpos (N, 7)."""
        c = self.cfg
        f = c.assist_kp * (target[:, :3] - st["pos"][:, 0]) - c.assist_kd * st["vel"][:, 0]
        f *= np.minimum(1.0, c.assist_max_force / np.maximum(np.linalg.norm(f, axis=-1), 1e-9))[:, None]
        r_ref = Rotation.from_quat(target[:, [4, 5, 6, 3]]).as_matrix()
        err = Rotation.from_matrix(r_ref @ np.swapaxes(st["rot"][:, 0], 1, 2)).as_rotvec()
        tq = c.assist_rot_kp * err - c.assist_rot_kd * st["angvel"][:, 0]
        tq *= np.minimum(1.0, c.assist_max_torque / np.maximum(np.linalg.norm(tq, axis=-1), 1e-9))[:, None]
        return c.assist * np.concatenate([f, tq], 1)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Returns obs, reward, terminated, timed_out, reward terms; done envs are already reset."""
        n, env, spec = self.cfg.num_envs, np.arange(self.cfg.num_envs), self.spec
        nxt = self._clip_frame(env, 1)
        ctrl = spec.actions_to_ctrl(actions, self.pd_base(self.refs.qpos if self.refs.observed_qpos is None
                                                          else self.refs.observed_qpos))
        self._walk_in_step(nxt)
        real = self._real_actor(env, nxt)
        self.real_hist = np.concatenate([self.real_hist[:, 1:], real[:, None]], 1)
        self._set_actor(env, real)
        wrench = self._assist(self._gather(), self.refs.qpos[nxt, :7]) if self.cfg.assist > 0 else None
        for i, d in enumerate(self.datas):
            d.ctrl[:] = ctrl[i]
            if wrench is not None:
                d.xfrc_applied[self.pelvis] = wrench[i]
            mujoco.mj_step(self.model, d, nstep=spec.substeps)
        self.frame, self.steps = nxt, self.steps + 1
        st = self._gather()
        finite = np.all(np.isfinite(st["pos"].reshape(n, -1)), 1) & np.all(np.isfinite(st["vel"].reshape(n, -1)), 1)
        for k in st:
            st[k][~finite] = 0.0
        self._leash(env, st["pos"], dt=1.0 / spec.fps)
        feat = self_features(st["pos"], st["rot"], st["vel"], st["angvel"])
        pairs = np.concatenate([self.feat, feat], 1)
        self.transitions.append(pairs)
        self.feat = feat

        refs, f = self.refs, self.frame
        r_g = R.imitation(st["pos"], st["rot"], st["vel"], st["angvel"], refs.pos[f], refs.rot[f], refs.vel[f], refs.angvel[f])
        r_amp = self.amp_reward(pairs) if self.amp_reward is not None else np.zeros(n)
        r_energy = R.energy(st["torque"], st["speed"])
        r_default = R.default_pose(self._ground_local(st["pos"], st["rot"]), self.default_ground)
        r_root = R.root_proximity(st["pos"][:, 0], real[:, 0])
        past = np.stack([self._clip_frame(env, o) for o in range(-spec.actor_window + 1, 1)], 1)
        w = R.actor_weight(self._planned_actor(past), self.real_hist) if self.cfg.actor_aware else np.zeros(n)
        reward = np.where(finite, R.total(w, r_g, r_amp, r_energy, r_default, r_root), 0.0)

        fell = st["pos"][:, self.head, 2] < self.cfg.fall_head_frac * spec.height
        far = np.linalg.norm(st["pos"][:, 0] - refs.pos[f, 0], axis=-1) > self.cfg.max_root_dist
        # a body shoved off its reference by a walk-in is no failure of tracking: only its fall ends the episode
        terminated = ~finite | fell | (far & (self.mismatch < 0) & (self.walk_in[:, WALK_BEGIN] < 0))
        clip_end = f >= refs.starts[self.clip] + refs.lengths[self.clip] - 1
        timed_out = ~terminated & (clip_end | (self.steps >= self.cfg.episode_frames))
        self.last_terms = {
            "r_g": float(r_g.mean()), "r_amp": float(r_amp.mean()), "r_energy": float(r_energy.mean()),
            "r_default": float(r_default.mean()), "r_root": float(r_root.mean()), "w": float(w.mean()),
            "reward": float(reward.mean()), "terminated": float(terminated.mean()),
        }
        if self.cfg.auto_reset:
            self.reset(np.flatnonzero(terminated | timed_out))
        return self.observe(), reward.astype(np.float32), terminated, timed_out, self.last_terms

    def drain_transitions(self) -> np.ndarray:
        out = np.concatenate(self.transitions) if self.transitions else np.zeros((0, 2 * self.spec.self_dim))
        self.transitions = []
        return out
