"""The balance teacher (legs make the assist's wrench) and its distillation into the policy network.

A 0.2 s shove of 150 N on the pelvis of a standing reactor, no root assist: the
PD tracker alone falls over or stumbles off its spot, the teacher recovers and
stands where it stood. The reference's inverse-dynamics torques, fed forward,
track swaying references closer than feedback alone.
Then a few DAgger rounds on synthetic standing references: the student's fit to
the teacher improves and, run on its own, it follows the teacher's actions.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from humanx.cli import MODELS_DIR
from humanx.policy.distill import DistillConfig, distill
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.ppo import PPOConfig, Trainer
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import load_spec
from humanx.policy.teacher import BalanceTeacher, TeacherGains


@pytest.fixture(scope="module")
def standing():
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, synthetic_clips(2, 300, seed=0, motion=0.0))
    return spec, refs


def shove(spec, refs, force, use_teacher: bool) -> tuple[float, float]:
    """Lowest head height and final horizontal pelvis offset after a 0.2 s push at t = 1 s (4 s in all)."""
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False))
    env.start_at(np.array([0]))
    teacher = BalanceTeacher(env)
    d, head = env.datas[0], env.body_ids[spec.joint_names.index("head")]
    start, lowest = d.xpos[env.pelvis, :2].copy(), np.inf
    for t in range(120):
        d.xfrc_applied[env.pelvis, :3] = force if 30 <= t < 36 else 0.0
        env.step(teacher.actions() if use_teacher else np.zeros((1, env.model.nu)))
        lowest = min(lowest, d.xpos[head, 2])
    return lowest, float(np.linalg.norm(d.xpos[env.pelvis, :2] - start))


@pytest.mark.parametrize("force", [(-150.0, 0.0, 0.0), (0.0, 150.0, 0.0)])
def test_teacher_recovers_from_a_shove_that_fells_the_pd_tracker(standing, force):
    spec, refs = standing
    fall = 0.6 * spec.height
    pd_lowest, pd_offset = shove(spec, refs, force, use_teacher=False)
    assert pd_lowest < fall or pd_offset > 0.3, "the PD tracker stood the shove: the test proves nothing"
    lowest, offset = shove(spec, refs, force, use_teacher=True)
    assert lowest > 0.95 * 1.5, f"head went down to {lowest:.2f} m"
    assert offset < 0.05, f"pelvis ended {offset:.3f} m from where it stood"


def tracked(spec, refs, gains: TeacherGains, steps: int):
    """The teacher with `gains` tracking both clips of refs from their first frame, no assist: after each control step,
    (step, env, the reference frame each env was sent to)."""
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=2, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False))
    env.start_at(np.arange(2))
    teacher = BalanceTeacher(env, gains)
    for t in range(steps):
        frames = env._clip_frame(np.arange(2), 1)
        env.step(teacher.actions())
        yield t, env, frames


def joint_error(spec, refs, feedforward: float) -> float:
    """Mean |hinge angle - reference| (rad) over 3 s of the teacher tracking swaying references."""
    return float(np.mean([np.abs(d.qpos[env.act_qpos] - refs.qpos[f, env.act_qpos]).mean()
                          for _, env, frames in tracked(spec, refs, TeacherGains(feedforward=feedforward), 90)
                          for d, f in zip(env.datas, frames)]))


def test_inverse_dynamics_feedforward_cuts_the_joint_error():
    # measured (the PD base leading the reference, spec.pd_base): 0.0035 rad without, 0.0017 with, 0.0056 with the
    # torques' sign flipped
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, synthetic_clips(2, 120, seed=3, motion=1.0))
    without, with_ff = joint_error(spec, refs, 0.0), joint_error(spec, refs, 1.0)
    assert with_ff < 0.7 * without, (with_ff, without)


@pytest.mark.parametrize("refit_epochs", [0, 20])  # 20: the student then is a fresh one fitted to the whole buffer
def test_distilled_student_follows_the_teacher(standing, refit_epochs):
    spec, _ = standing
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, synthetic_clips(4, 300, seed=1, motion=0.5))
    torch.manual_seed(0)
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=8, assist=0.0, mismatch_prob=0.0, seed=0))
    trainer = Trainer(env, PPOConfig(hidden=(64, 64), amp=False))
    # 4 rounds x 32 steps x 8 envs = 1024 labelled states into a 600-state buffer: it wraps
    cfg = DistillConfig(rounds=4, steps_per_round=32, beta_rounds=2, epochs=8, batch=256, buffer=600,
                        refit_epochs=refit_epochs)
    log, refit_log, _ = distill(trainer, env, cfg, progress=False)
    assert [r["buffer"] for r in log] == [256, 512, 600, 600]
    assert log[-1]["loss"] < 0.5 * log[0]["loss"], [r["loss"] for r in log]
    assert len(refit_log) == refit_epochs
    if refit_epochs:  # it starts from fresh weights: its first epoch's loss is far above its last
        assert refit_log[-1]["holdout_loss"] < 0.5 * refit_log[0]["loss"], refit_log

    # On its own (no teacher in control), on states it reaches itself: close to what the teacher would do.
    check = TrackingEnv(spec, refs, EnvConfig(num_envs=8, assist=0.0, mismatch_prob=0.0, seed=7))
    teacher, actor = BalanceTeacher(check), trainer.runner.alg.actor
    err, scale = [], []
    obs = check.observe()
    for _ in range(60):
        label = teacher.actions()
        with torch.no_grad():
            act = actor(TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[8])).numpy()
        err.append(np.mean((act - label) ** 2)), scale.append(np.mean(label**2))
        obs = check.step(act)[0]
        check.drain_transitions()
    assert np.mean(err) < 0.25 * np.mean(scale), (np.mean(err), np.mean(scale))


def pelvis_height_error(spec, refs, weight: float) -> float:
    """Mean pelvis height minus the reference's (m) over the second of 2 s of standing, teacher with that weight share."""
    return float(np.mean([d.qpos[2] - refs.qpos[f, 2] for t, env, frames in tracked(spec, refs, TeacherGains(weight=weight), 60)
                          if t >= 30 for d, f in zip(env.datas, frames)]))


def test_the_weight_share_lifts_the_stance_legs(standing):
    # measured: 3.7 mm below the reference with no share, 3.6 mm below at the default 0.25, 4.3 mm above with all of it
    spec, refs = standing
    none, full = pelvis_height_error(spec, refs, 0.0), pelvis_height_error(spec, refs, 1.0)
    assert none < -0.002 < 0.002 < full, (none, full)


def stand_off(spec, refs, offset, support: float) -> tuple[float, float]:
    """A body put `offset` (m, horizontal) beside a still reference, 5 s of the teacher with that support share:
    lowest head height, and how far the pelvis moved from where it was put."""
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False))
    env.start_at(np.array([0]))
    d, head = env.datas[0], env.body_ids[spec.joint_names.index("head")]
    d.qpos[:2] += offset
    mujoco.mj_forward(env.model, d)
    teacher, start, lowest = BalanceTeacher(env, TeacherGains(support=support)), d.xpos[env.pelvis, :2].copy(), np.inf
    for _ in range(150):
        env.step(teacher.actions())
        lowest = min(lowest, d.xpos[head, 2])
    return lowest, float(np.linalg.norm(d.xpos[env.pelvis, :2] - start))


@pytest.mark.parametrize("offset", [(0.0, 0.1), (-0.1, 0.0)])
def test_a_body_beside_a_still_reference_stands_where_it_is(standing, offset):
    # measured: 10 cm beside the reference, support 0 walked 1.4-1.6 m and fell; the default 0.75 moved 1-2 cm, and
    # 5.3 cm sideways once the standing pose put the feet under the hips (session 35: a narrower base)
    spec, refs = standing
    fall = 0.6 * spec.height
    lowest, moved = stand_off(spec, refs, np.array(offset), support=0.0)
    assert lowest < fall or moved > 0.3, "without the support term the body stood too: the test proves nothing"
    lowest, moved = stand_off(spec, refs, np.array(offset), support=TeacherGains().support)
    assert lowest > 0.95 * 1.5, f"head went down to {lowest:.2f} m"
    assert moved < 0.1, f"pelvis moved {moved:.3f} m from where it stood"


def test_with_a_leash_the_teacher_aims_at_the_reference_the_policy_observes(standing):
    """A body 0.2 m beside a still reference, leash 0.03 m: the teacher's action is the one it gives, without a
    leash, beside that reference moved by the leash's shift (0.17 m), so DAgger's labels match what the student
    sees. Without the shift in the teacher they differ (it would step back 0.2 m)."""
    import dataclasses

    spec, refs = standing
    cfg = EnvConfig(num_envs=1, assist=0.0, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False)
    leashed = TrackingEnv(dataclasses.replace(spec, ref_leash=0.03), refs, cfg)
    leashed.start_at(np.array([0]), np.array([[0.2, 0.0, 0.0]]))
    shift = leashed.ref_shift[0].copy()
    assert shift == pytest.approx([0.17, 0.0])
    moved = dataclasses.replace(refs, qpos=refs.qpos.copy(), pos=refs.pos.copy())
    moved.qpos[:, :2] += shift
    moved.pos[..., :2] += shift.astype(np.float32)
    free = TrackingEnv(spec, moved, cfg)
    free.start_at(np.array([0]), np.array([[0.03, 0.0, 0.0]]))
    assert np.allclose(free.datas[0].qpos, leashed.datas[0].qpos, atol=1e-6)  # the same body, in the same place
    plain = TrackingEnv(spec, refs, cfg)
    plain.start_at(np.array([0]), np.array([[0.2, 0.0, 0.0]]))
    a_leashed, a_free, a_plain = (BalanceTeacher(e).actions() for e in (leashed, free, plain))
    assert np.abs(a_leashed - a_free).max() < 1e-3 * np.abs(a_free).max()
    assert np.abs(a_plain - a_free).max() > 0.1 * np.abs(a_free).max()
