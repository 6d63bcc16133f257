"""The look-ahead teacher: roll-outs on copies that leave the tracked body alone, and a walk it keeps up with where
the balance teacher falls behind."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanx.cli import MODELS_DIR
from humanx.data.procedural import generate_clip
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.evaluate import clip_metrics
from humanx.policy.lookahead import LookaheadConfig, LookaheadTeacher
from humanx.policy.recovery import still_windows
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import load_spec
from humanx.policy.teacher import BalanceTeacher

SPEC = load_spec(MODELS_DIR / "humanoid.xml")


def make_env(clips, n=2):
    refs = build_reference_set(mujoco.MjModel.from_xml_path(SPEC.xml_path), SPEC, clips)
    env = TrackingEnv(SPEC, refs, EnvConfig(num_envs=n, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False,
                                          actor_collisions=False))
    env.start_at(np.arange(n) % refs.clips)
    return env


def test_the_roll_outs_leave_the_env_alone_and_no_shift_is_the_balance_teacher():
    env = make_env(synthetic_clips(2, 120, seed=3, motion=1.0))
    plain = BalanceTeacher(env)
    ahead = LookaheadTeacher(env, cfg=LookaheadConfig(candidates=((0, 0),), horizon=5))
    for _ in range(10):
        env.step(plain.actions())
    before = [(d.qpos.copy(), d.qvel.copy(), d.time) for d in env.datas], env.frame.copy(), env.real_hist.copy()
    expected = plain.actions()
    got = ahead.actions()
    np.testing.assert_array_equal(got, expected)
    for (q, v, t), d in zip(before[0], env.datas):
        np.testing.assert_array_equal(d.qpos, q)
        np.testing.assert_array_equal(d.qvel, v)
        assert d.time == t
    np.testing.assert_array_equal(env.frame, before[1])
    np.testing.assert_array_equal(env.real_hist, before[2])


def track(env, teacher) -> dict:
    n = env.refs.lengths[0]
    traj = np.empty((n, len(SPEC.joint_names), 3))
    traj[0] = env.datas[0].xpos[env.body_ids]
    for f in range(1, n):
        env.step(teacher.actions())
        traj[f] = env.datas[0].xpos[env.body_ids]
    ankles = [SPEC.joint_names.index(f"{s}_ankle") for s in ("left", "right")]
    return clip_metrics(traj, env.refs.pos[:n], env.head, ankles, env.cfg.fall_head_frac * SPEC.height, False)


def test_the_look_ahead_keeps_up_with_a_walk_to_a_handshake_that_the_balance_teacher_falls_behind():
    clip = generate_clip("handshake", 0)  # the reactor walks 1.5 m up to the actor
    plain = track(env := make_env([clip], n=1), BalanceTeacher(env))
    assert not plain["success"], "the balance teacher tracks this clip: it proves nothing, take another seed"
    ahead = track(env := make_env([clip], n=1), LookaheadTeacher(env))
    assert ahead["success"], ahead


def test_a_cost_on_the_speed_left_at_the_horizon_keeps_the_look_ahead_from_overshooting_a_still_reference():
    """Started 0.1 m in front of a standing reference, the look-ahead that scores only the distance steps back
    towards it, overshoots and walks off backwards until it falls; the roll-outs' end speed counted, it stands."""
    window = still_windows([generate_clip("idle", 2)], 91, SPEC.fps, 0.05, 1)
    assert window, "this clip no longer stands still for 3 s: take another seed"
    heads = {}
    for end_speed_cost in (0.0, 5.0):
        env = make_env(window, n=1)
        fwd = env.refs.rot[0, 0, :, 0]  # the pelvis's x axis: the person's forward
        env.start_at(np.array([0]), 0.1 * np.array([[fwd[0], fwd[1], 0.0]]) / np.linalg.norm(fwd[:2]))
        teacher = LookaheadTeacher(env, cfg=LookaheadConfig(end_speed_cost=end_speed_cost))
        low = np.inf
        for _ in range(90):
            env.step(teacher.actions())
            low = min(low, env.datas[0].xpos[env.body_ids][env.head, 2])
        heads[end_speed_cost] = low
    fall = env.cfg.fall_head_frac * SPEC.height
    assert heads[0.0] < fall, "the plain look-ahead stands here: the test proves nothing, take another seed"
    assert heads[5.0] > fall, heads
