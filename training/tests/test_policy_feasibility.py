"""feasibility.py: the centre of pressure a reference asks of the floor, on constructed motions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanx.cli import MODELS_DIR
from humanx.data.clip import FPS
from humanx.data.procedural import generate_clip
from humanx.policy.feasibility import cop_outside_support, distance_outside
from humanx.policy.reference import qpos_from_clip
from humanx.policy.spec import load_spec

T = 30


@pytest.fixture(scope="module")
def standing():
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    qpos0 = qpos_from_clip(model, spec, generate_clip("idle", 2_000_001))[0]
    return model, np.repeat(qpos0[None], T, 0)


def test_distance_outside_a_square():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    assert distance_outside(square, np.array([0.5, 0.2])) == 0.0
    assert distance_outside(square, np.array([2.0, 0.5])) == pytest.approx(1.0)
    assert distance_outside(square, np.array([-3.0, -4.0])) == pytest.approx(5.0)
    assert distance_outside(square[:2], np.array([0.5, 0.0])) == np.inf  # no polygon: no support


def test_standing_still_is_feasible(standing):
    model, qpos = standing
    out = cop_outside_support(model, qpos, np.zeros((T, model.nv)), FPS)
    assert np.all(out == 0.0)


def test_a_pelvis_sliding_off_with_planted_feet_would_need_a_cop_beyond_them(standing):
    """The whole standing body accelerated sideways at 4 m/s² (feet sliding with it, so they stay on the floor):
    the floor would have to push at about h·a/g ≈ 0.3 m beside the centre of mass, well outside the feet."""
    model, qpos = standing
    qpos, qvel = qpos.copy(), np.zeros((T, model.nv))
    t = np.arange(T) / FPS
    qpos[:, 1] += 0.5 * 4.0 * t**2
    qvel[:, 1] = 4.0 * t
    out = cop_outside_support(model, qpos, qvel, FPS)
    assert np.all(out[2:-2] > 0.15), out
    gentle = qpos.copy()
    gentle[:, 1] = qpos[0, 1] + 0.5 * 0.2 * t**2  # 0.2 m/s²: the CoP shifts ~2 cm, inside the feet
    qvel[:, 1] = 0.2 * t
    assert np.all(cop_outside_support(model, gentle, qvel, FPS)[2:-2] == 0.0)


def test_dropping_faster_than_gravity_needs_the_floor_to_pull(standing):
    model, qpos = standing
    qpos, qvel = qpos.copy(), np.zeros((T, model.nv))
    t = np.arange(T) / FPS
    qpos[:, 2] -= 0.5 * 12.0 * t**2
    qvel[:, 2] = -12.0 * t
    assert np.all(np.isinf(cop_outside_support(model, qpos, qvel, FPS)[2:-2]))


def test_the_cop_moves_against_the_acceleration(standing):
    """Speeding up forward puts the CoP behind the centre of mass, past the short heel (7.7 cm behind the ankle);
    backward puts it ahead, where the toes still hold it. Measured at 1.5 m/s²: 4.7 cm outside / inside. A sign
    error in the CoP swaps the two."""
    model, qpos = standing
    d = mujoco.MjData(model)
    d.qpos[:] = qpos[0]
    mujoco.mj_kinematics(model, d)
    forward = d.xmat[model.body("pelvis").id].reshape(3, 3)[:2, 0]  # the pelvis's x axis faces forward
    forward /= np.linalg.norm(forward)
    t = np.arange(T) / FPS
    out = {}
    for a in (1.5, -1.5):
        q, v = qpos.copy(), np.zeros((T, model.nv))
        q[:, :2] += 0.5 * a * t[:, None] ** 2 * forward
        v[:, :2] = a * t[:, None] * forward
        out[a] = cop_outside_support(model, q, v, FPS)[2:-2]
    assert np.all(out[1.5] > 0.02), out[1.5]
    assert np.all(out[-1.5] == 0.0), out[-1.5]
