"""Episodes started off their reference (EnvConfig.start_offset*, TrackingEnv.start_at's shift) and the recovery
check built on them (policy/recovery.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from humanx.data.clip import REACTOR
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.evaluate import TEACHER, teacher_actions
from humanx.policy.recovery import RecoveryBudget, offset_recovery, still_windows
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import leash_json


@pytest.fixture(scope="module")
def refs(model, spec):
    return build_reference_set(model, spec, synthetic_clips(2, 60, seed=3))


def _yaw(rot):
    return np.arctan2(rot[1, 0], rot[0, 0])


def test_a_share_of_training_episodes_starts_moved_and_turned_about_the_pelvis(spec, refs):
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=24, start_offset_prob=1.0, start_offset=0.3, start_yaw=0.3, seed=2))
    off, turn = [], []
    for i, d in enumerate(env.datas):
        ref = refs.pos[env.frame[i], 0]
        off.append(np.linalg.norm(d.xpos[env.pelvis, :2] - ref[:2]))
        assert d.xpos[env.pelvis, 2] == pytest.approx(ref[2], abs=1e-9)  # turned about the vertical only
        turn.append(abs(np.angle(np.exp(1j * (_yaw(d.xmat[env.pelvis].reshape(3, 3)) - _yaw(refs.rot[env.frame[i], 0]))))))
    assert 0 < min(off) and max(off) <= 0.3 + 1e-9 and np.median(off) > 0.1
    assert max(turn) <= 0.3 + 1e-9 and np.median(turn) > 0.05
    still = TrackingEnv(spec, refs, EnvConfig(num_envs=8, seed=2))  # the default: on the reference
    assert max(np.linalg.norm(d.xpos[still.pelvis] - refs.pos[still.frame[i], 0]) for i, d in enumerate(still.datas)) < 1e-9


def test_start_at_moves_each_body_by_its_shift_and_turns_it_with_its_velocity(spec, refs):
    qvel = refs.qvel.copy()
    qvel[refs.starts[1], :3] = [0.3, 0.1, 0.05]  # the synthetic reactor stands: give its start a velocity to turn
    refs = dataclasses.replace(refs, qvel=qvel)
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=2, auto_reset=False))
    env.start_at(np.array([0, 1]))
    head, v0 = env.body_ids[spec.joint_names.index("head")], [d.qvel[:3].copy() for d in env.datas]
    before = [(d.xpos[env.pelvis].copy(), d.xpos[head].copy()) for d in env.datas]
    env.start_at(np.array([0, 1]), np.array([[0.2, -0.1, 0.0], [0.0, 0.0, np.pi / 2]]))
    (p0, _), (p1, h1) = before
    d0, d1 = env.datas
    assert np.allclose(d0.xpos[env.pelvis] - p0, [0.2, -0.1, 0.0], atol=1e-9)
    assert np.allclose(d1.xpos[env.pelvis], p1, atol=1e-9)
    r = h1 - p1  # a quarter turn about the pelvis: (x, y) -> (-y, x)
    assert np.allclose(d1.xpos[head] - d1.xpos[env.pelvis], [-r[1], r[0], r[2]], atol=1e-9)
    assert np.allclose(d1.qvel[:3], [-v0[1][1], v0[1][0], v0[1][2]], atol=1e-9)


def test_start_at_can_start_frames_into_a_clip(spec, refs):
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=2, auto_reset=False))
    env.start_at(np.array([0, 1]), frames=np.array([5, 0]))
    assert list(env.frame) == [refs.starts[0] + 5, refs.starts[1]]
    assert np.allclose(env.datas[0].qpos, refs.qpos[refs.starts[0] + 5])
    with pytest.raises(ValueError, match="frame inside its clip"):
        env.start_at(np.array([0, 1]), frames=np.array([refs.lengths[0], 0]))


def test_still_windows_are_cut_where_the_reactor_stands():
    walks_then_stands, walks = synthetic_clips(2, 120, seed=1, motion=0.0)
    walk = np.minimum(np.arange(120), 60)[:, None] / 30.0  # 1 m/s for 2 s, then still
    walks_then_stands.positions[:, REACTOR, :, 0] += walk
    walks.positions[:, REACTOR, :, 0] += np.arange(120)[:, None] / 30.0
    found = still_windows([walks_then_stands, walks], 31, 30.0, 0.05, 5)
    assert len(found) == 1 and found[0].frames == 31
    assert found[0].meta["from_frame"] >= 59
    assert np.allclose(found[0].angles, walks_then_stands.angles[found[0].meta["from_frame"]:][:31])


def test_recovery_tells_a_controller_that_stands_from_one_that_falls(spec):
    clips = synthetic_clips(2, 60, seed=5, motion=0.0)
    budget = RecoveryBudget(radii=(0.03,), directions=2, seconds=1.5, windows=2)
    stands = offset_recovery(spec, clips, teacher_actions(TEACHER), budget, log=lambda m: None)
    rng = np.random.default_rng(0)
    flails = offset_recovery(spec, clips, lambda env: (lambda obs: 4.0 * rng.standard_normal((len(obs), 63))),
                             budget, log=lambda m: None)
    (s,), (f,) = stands["rows"], flails["rows"]
    assert s["runs"] == f["runs"] == 4
    assert s["recovered"] == 1.0 and s["fell"] == 0.0 and s["median_final_m"] < 0.1
    assert f["fell"] == 1.0 and f["recovered"] == 0.0


def test_eval_recovery_prints_a_row_per_radius_and_refuses_bad_input_in_one_line(tmp_path, capsys):
    from humanx.cli import main
    from humanx.data.clip import save_clips

    save_clips(tmp_path / "still.npz", synthetic_clips(1, 60, seed=5, motion=0.0))
    args = ["eval-recovery", "--test", str(tmp_path / "still.npz"), "--no-policy", "--teacher", "--directions", "1",
            "--seconds", "1", "--windows", "1"]
    assert main(args + ["--radii", "0", "0.03"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith(TEACHER)]
    assert [r.split(" | ")[1:3] for r in rows] == [["0", "100%"], ["0.03", "100%"]]
    assert main(args + ["--radii", "-0.1"]) != 0
    assert "--radii and --push must be >= 0" in capsys.readouterr().err
    assert main(args + ["--radii", "0", "--push", "-0.2"]) != 0
    assert "--radii and --push must be >= 0" in capsys.readouterr().err
    assert main(args + ["--radii", "0", "--push", "0.2"]) == 0
    assert "sliding at 0.2 m/s" in capsys.readouterr().out


def test_a_pushed_start_slides_the_whole_body_and_training_draws_pushes(spec, refs):
    cfg = EnvConfig(num_envs=2, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False)
    env = TrackingEnv(spec, refs, cfg)
    env.start_at(np.array([0, 0]), push=np.array([[0.3, 0.0], [0.0, -0.2]]))
    v = np.stack([d.qvel[:2] for d in env.datas]) - refs.qvel[env.frame, :2]
    assert v == pytest.approx(np.array([[0.3, 0.0], [0.0, -0.2]]))
    pushed = TrackingEnv(spec, refs, dataclasses.replace(cfg, num_envs=64, start_push_prob=0.5, start_push=0.4))
    speed = np.linalg.norm(np.stack([d.qvel[:2] for d in pushed.datas]) - refs.qvel[pushed.frame, :2], axis=1)
    assert 16 < np.sum(speed > 1e-9) < 48 and speed.max() <= 0.4 + 1e-9


def test_the_leash_keeps_the_observed_reference_near_the_body_and_lets_it_go_back(spec, refs):
    leashed = dataclasses.replace(spec, ref_leash=0.03, ref_leash_return=0.3)
    cfg = EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False)
    free, env = TrackingEnv(spec, refs, cfg), TrackingEnv(leashed, refs, cfg)
    for e in (free, env):
        e.start_at(np.array([0]), np.array([[0.2, 0.0, 0.0]]))
    pelvis = env.datas[0].xpos[env.pelvis, :2]
    assert np.linalg.norm(pelvis - (refs.pos[env.frame[0], 0, :2] + env.ref_shift[0])) == pytest.approx(0.03)
    # the observation is the free one with every reference joint moved by the shift (turned into the heading frame)
    sl, K = spec.slices["ref_pos"], len(spec.ref_offsets)
    moved = (env.observe()[0, sl] - free.observe()[0, sl]).reshape(K, -1, 3)
    assert np.allclose(moved, moved[0, 0], atol=1e-5) and moved[0, 0, 2] == pytest.approx(0.0, abs=1e-5)
    assert np.linalg.norm(moved[0, 0]) == pytest.approx(0.17, abs=1e-5)
    for _ in range(5):
        env.step(np.zeros((1, len(spec.actuator_names))))
        gap = env.datas[0].xpos[env.pelvis, :2] - (refs.pos[env.frame[0], 0, :2] + env.ref_shift[0])
        assert np.linalg.norm(gap) <= 0.03 + 1e-9
    # a body standing where the leash moved the reference: the shift shrinks by return speed × dt, no faster
    here = refs.pos[env.frame[[0]]] + [0.05, 0.0, 0.0]  # the whole body 5 cm along x
    env.ref_shift[0] = [0.05, 0.0]
    for shift in (0.035, 0.02, 0.02):  # then held: the body stands 5 cm off, 3 cm is the most the leash lets it
        env._leash(np.array([0]), here, dt=0.05)
        assert env.ref_shift[0] == pytest.approx([shift, 0.0])
    assert not free.ref_shift.any()  # radius 0: off


def test_the_leash_does_not_carry_a_reference_that_comes_to_the_body_past_it(model, spec):
    """The page's planner moves its plans to a displaced body; a shift kept from before would then put the observed
    reference beyond the body, in the direction it drifted (docs/policy/README.md, session 29)."""
    still = build_reference_set(model, spec, synthetic_clips(1, 60, seed=5, motion=0.0))
    leashed = dataclasses.replace(spec, ref_leash=0.03, ref_leash_return=0.0)
    env = TrackingEnv(leashed, still, EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False))
    env.start_at(np.array([0]), np.array([[0.15, 0.0, 0.0]]))
    body = env.datas[0].xpos[env.pelvis, :2].copy()
    assert env.ref_shift[0] == pytest.approx([0.12, 0.0])
    # the plan's frames ahead come to the body: those frames are not shifted past it
    sl, K = spec.slices["ref_pos"], len(spec.ref_offsets)
    before = env.observe()[0, sl].reshape(K, -1, 3)
    far = np.array(spec.ref_offsets) >= spec.ref_offsets[-1] // 2
    env.refs.pos[env.frame[0] + np.array(spec.ref_offsets)[far], :, :2] += body - still.pos[env.frame[0], 0, :2]
    after = env.observe()[0, sl].reshape(K, -1, 3)
    assert np.allclose(after[~far], before[~far], atol=1e-5)
    assert np.allclose(after[far, 0, :2], 0.0, atol=1e-4)  # the reference pelvis is on the body's there, not 0.12 m past
    # and when the present frame has come to the body, the shift is gone
    env._leash(np.array([0]), still.pos[env.frame[[0]]], dt=0.0)
    assert np.allclose(env.ref_shift[0], 0.0)


def test_the_leash_measures_its_anchor_so_that_a_lean_over_planted_feet_does_not_move_the_reference(model, spec):
    """Anchored on the pelvis, a body that leaned back over its feet dragged the observed reference back with it, feet
    and all, and then saw no lean to correct (docs/policy/README.md, session 31); anchored on the ankles it does."""
    still = build_reference_set(model, spec, synthetic_clips(1, 60, seed=5, motion=0.0))
    cfg = EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False)
    ankles = ("left_ankle", "right_ankle")
    envs = {a: TrackingEnv(dataclasses.replace(spec, ref_leash=0.03, ref_leash_return=0.0, ref_leash_anchor=a), still, cfg)
            for a in (("pelvis",), ankles)}
    lean = still.pos[envs[ankles].frame[[0]]].copy()
    moved = np.ones(len(spec.joint_names), bool)
    moved[[spec.joint_names.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]] = False
    lean[:, moved, 0] -= 0.1  # everything but the feet 10 cm back
    for a, env in envs.items():
        env.start_at(np.array([0]))
        env._leash(np.array([0]), lean, dt=0.0)
    assert envs[("pelvis",)].ref_shift[0] == pytest.approx([-0.07, 0.0])
    assert envs[ankles].ref_shift[0] == pytest.approx([0.0, 0.0])
    # moved as a whole, both keep their anchor within the radius: the ankles' midpoint 3 cm from the body's
    env = envs[ankles]
    env.start_at(np.array([0]), np.array([[0.2, 0.1, 0.0]]))
    feet = [spec.joint_names.index(n) for n in ankles]
    body = env.datas[0].xpos[env.body_ids[feet], :2].mean(0)
    ref = still.pos[env.frame[0], feet, :2].mean(0) + env.ref_shift[0]
    assert np.linalg.norm(body - ref) == pytest.approx(0.03)
    with pytest.raises(ValueError, match="anchor"):
        leash_json(0.03, 0.0, ("no_such_joint",), spec.joint_names)
