"""A look-ahead teacher: the balance teacher, steered by short roll-outs of itself.

The balance teacher (teacher.py) reacts to the body's error now. Where the reactor walks it fails by falling
behind or running past the reference with its head still up (docs/policy/README.md): where the next foot must
land to keep pace is decided by what happens over the next half second, which a feedback rule does not see.
Here, every `every` control steps and for every env, copies of the simulator state run the teacher `horizon`
steps ahead with each of a few shifts of its swing-foot and pelvis targets (forward, back and sideways along the
reference's walk), and the env then runs the teacher with the shift whose roll-out kept closest to the
reference (mean joint distance, the success metric's; a fall costs the rest of the horizon). This is sampling
MPC over one decision (as MuJoCo MPC's predictive samplers, with the teacher as the nominal controller); like
the balance teacher it reads privileged state, so the policy is distilled from it (distill.py).

Measured (no assist; `humanx eval-policy --no-pd --no-phc --no-policy --teacher --lookahead --doc ''`): the 126
test clips 77.0 % -> 93.7 % (hug 1 -> 9, push 6 -> 9, high five 3 -> 8, handshake 3 -> 7 of 9; E_mpjpe over all
clips 161.6 -> 35.1 mm), the 126 validation clips 99 -> 118, at 34x the balance teacher's cost. On the plain
teacher's 27 failed validation clips: only the swing target shifted (0.06 m steps) 7 fixed, with the pelvis's
target shifted by half as much 16, by as much 20 (these defaults), the pelvis's alone 15; 5 candidates every 5
steps over 12: 13; the shifts weighted by exp(-cost / T) instead of the best one (MPPI): 17 (T 0.1), 9 (T 0.4).

Scored on the distance alone, a body started 0.1 m in front of a still reference steps back, overshoots and walks off
backwards: every half-second roll-out that heads for the reference looks best, whatever speed it ends with. With the
pelvis's ground-speed error at the horizon's end as a cost (`end_speed_cost`), 8 still test windows x 2 directions
started 0.1 / 0.2 / 0.3 m off fell in 0 / 0 / 0 % of the runs instead of 38 / 38 / 25 % (weight 1: 0 / 0 / 12 %,
2: 0 / 6 / 12 %), and it tracks 39 of every third validation clip (42) against 38 (docs/policy/README.md, session 26).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .env import EnvConfig, TrackingEnv
from .teacher import BalanceTeacher, TeacherGains

# the env state that the roll-outs copy besides MjData
_ENV_STATE = ("clip", "frame", "start", "steps", "mismatch", "real_hist", "feat", "ref_shift", "obs_shift", "walk_in", "actor_shift")


@dataclass
class LookaheadConfig:
    horizon: int = 15  # control steps each candidate is rolled out (0.5 s, about one step of a walk)
    every: int = 3  # control steps between choices
    swing_step: float = 0.1  # m, the swing-foot target's shift per unit of a candidate
    pelvis_step: float = 0.1  # m, the pelvis target's
    # candidate shifts in units of the steps: (along the walk, to its left); the first, no shift, wins ties
    candidates: tuple = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (2, 0), (-2, 0))
    fall_cost: float = 10.0  # m per remaining step of the horizon, for a roll-out whose head goes below the fall line
    # m per m/s of the pelvis's ground velocity off the reference's at the horizon's end: a roll-out that ends near
    # the reference but still moving overshoots after it (0: off, as before session 26)
    end_speed_cost: float = 5.0


class LookaheadTeacher:
    def __init__(self, env: TrackingEnv, gains: TeacherGains | None = None, cfg: LookaheadConfig | None = None,
                 tau_ref: np.ndarray | None = None) -> None:
        """`tau_ref`: as BalanceTeacher's."""
        self.env, self.cfg = env, cfg or LookaheadConfig()
        self.teacher = BalanceTeacher(env, gains, tau_ref)
        k = len(self.cfg.candidates)
        # The roll-outs run on the env's own model (its collision settings) in an env of k MjData.
        self.scratch = TrackingEnv(env.spec, env.refs, EnvConfig(num_envs=k, assist=0.0, actor_noise=0.0,
                                                                  mismatch_prob=0.0, auto_reset=False), model=env.model)
        self.rollout_teacher = BalanceTeacher(self.scratch, gains, tau_ref=self.teacher.tau_ref)
        self.units = np.array(self.cfg.candidates, dtype=float)
        self.due = np.zeros(env.cfg.num_envs, dtype=int)  # control steps until each env's next choice
        self.fall_line = env.cfg.fall_head_frac * env.spec.height

    def _directions(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors along env i's reference walk over the horizon (the pelvis heading if it barely moves), left."""
        env = self.env
        f0 = env.frame[i]
        f1 = env._clip_frame(np.array([i]), self.cfg.horizon)[0]
        walk = env.refs.qpos[f1, :2] - env.refs.qpos[f0, :2]
        if np.linalg.norm(walk) < 0.05:
            walk = env.datas[i].xmat[env.pelvis].reshape(3, 3)[:2, 0]
        fwd = walk / max(np.linalg.norm(walk), 1e-9)
        return fwd, np.array([-fwd[1], fwd[0]])

    def _choose(self, i: int) -> np.ndarray:
        env, sim, cfg = self.env, self.scratch, self.cfg
        sim.refs = env.refs
        for d in sim.datas:
            mujoco.mj_copyData(d, env.model, env.datas[i])
        for name in _ENV_STATE:
            getattr(sim, name)[:] = getattr(env, name)[i]
        fwd, left = self._directions(i)
        shifts = self.units[:, :1] * fwd + self.units[:, 1:] * left
        self.rollout_teacher.swing_offset[:] = cfg.swing_step * shifts
        self.rollout_teacher.pelvis_offset[:] = cfg.pelvis_step * shifts
        k = len(shifts)
        cost, alive = np.zeros(k), np.ones(k, bool)
        horizon = cfg.horizon
        for h in range(horizon):
            sim.step(self.rollout_teacher.actions())
            sim.transitions.clear()
            pos = np.stack([d.xpos[sim.body_ids] for d in sim.datas])
            ref = env.refs.pos[sim.frame].copy()
            ref[..., :2] += sim.ref_shift[:, None]  # the leashed reference, as the policy observes it
            err = np.linalg.norm(pos - ref, axis=-1).mean(-1)
            fell = alive & (pos[:, sim.head, 2] < self.fall_line)
            cost += np.where(alive, err, 0.0) + np.where(fell, cfg.fall_cost * (horizon - h), 0.0)
            alive &= ~fell
        if cfg.end_speed_cost:
            dv = np.stack([d.qvel[:2] for d in sim.datas]) - env.refs.qvel[sim.frame, :2]
            cost += np.where(alive, cfg.end_speed_cost * np.linalg.norm(dv, axis=1), 0.0)
        cost[0] -= 1e-6
        return shifts[int(np.argmin(cost))]

    def actions(self) -> np.ndarray:
        """(N, nu) the balance teacher's actions with each env's chosen shifts (chosen anew where due)."""
        env, cfg = self.env, self.cfg
        restarted = env.steps == 0
        for i in np.flatnonzero((self.due <= 0) | restarted):
            shift = self._choose(i)
            self.due[i] = cfg.every
            self.teacher.swing_offset[i] = cfg.swing_step * shift
            self.teacher.pelvis_offset[i] = cfg.pelvis_step * shift
        self.due -= 1
        return self.teacher.actions()
