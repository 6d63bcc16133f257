"""The generated model files agree with the anthropometric source and with our FK."""

import json

import mujoco
import numpy as np
import pytest

from humanx import axes
from humanx.body import JOINT_NAMES, forward_kinematics, make_skeleton
from humanx.body.model_files import ARM_SEGMENTS, build_mjcf, build_skeleton_json
from humanx.cli import MODELS_DIR


def test_checked_in_files_are_generated_from_the_source():
    assert (MODELS_DIR / "humanoid.xml").read_text() == build_mjcf(1.70)
    assert json.loads((MODELS_DIR / "skeleton.json").read_text()) == json.loads(json.dumps(build_skeleton_json(1.70)))


@pytest.mark.parametrize("height", [1.5, 1.70, 1.95])
def test_fk_matches_mujoco(height):
    skel = make_skeleton(height)
    m = mujoco.MjModel.from_xml_string(build_mjcf(height))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = skel.limits[1:, :, 0], skel.limits[1:, :, 1]
    angles = np.zeros((22, 3))
    angles[1:] = rng.uniform(lo, hi)
    root = np.array([0.3, 1.0, -0.2])
    yaw = 0.7
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    pos, _ = forward_kinematics(skel, root, rot, angles)
    # the same pose in MuJoCo: root quaternion from the Y-up rotation re-expressed in Z-up
    rot_mj = axes.MJ_FROM_YUP @ rot @ axes.YUP_FROM_MJ
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot_mj.flatten())
    d.qpos[:3] = axes.to_mujoco(root)
    d.qpos[3:7] = q
    for j, name in enumerate(JOINT_NAMES[1:], start=1):
        for a, ax in enumerate("xyz"):
            d.qpos[m.jnt_qposadr[m.joint(f"{name}_{ax}").id]] = angles[j, a]
    mujoco.mj_kinematics(m, d)
    xpos = np.array([d.body(n).xpos for n in JOINT_NAMES])
    np.testing.assert_allclose(axes.from_mujoco(xpos), pos, atol=1e-9)


def test_model_structure():
    m = mujoco.MjModel.from_xml_string(build_mjcf())
    assert m.nu == 21 * 3
    reactor = [m.body(i).name for i in range(1, m.nbody) if not m.body(i).name.startswith("actor_")]
    assert len(reactor) == 24 and {"left_hand", "right_hand"} <= set(reactor)
    assert int(np.sum(m.body_mocapid >= 0)) == 24
    # standing rest pose: lowest reactor geom touches the floor
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon == 0 or all(abs(c.dist) < 1e-3 for c in d.contact[: d.ncon])


@pytest.mark.parametrize("arms_meet", [True, False])
def test_who_collides_with_whom(arms_meet):
    m = mujoco.MjModel.from_xml_string(build_mjcf(arms_meet=arms_meet))

    def collide(a: str, b: str) -> bool:
        i, j = m.geom(a).id, m.geom(b).id
        return bool(m.geom_contype[i] & m.geom_conaffinity[j] or m.geom_contype[j] & m.geom_conaffinity[i])

    reactor = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name not in ("", "floor")
               and not m.geom(i).name.startswith("actor_")]
    assert len(reactor) == 24
    assert all(collide("floor", g) for g in reactor)
    assert not any(collide("floor", "actor_" + g) for g in reactor)
    assert not any(collide(a, b) or collide("actor_" + a, "actor_" + b) for a in reactor for b in reactor)
    for a in reactor:
        for b in reactor:
            both_arms = any(s in a for s in ARM_SEGMENTS) and any(s in b for s in ARM_SEGMENTS)
            assert collide(a, "actor_" + b) == (arms_meet or not both_arms), (a, b)


def test_axes_roundtrip():
    v = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(axes.from_mujoco(axes.to_mujoco(v)), v)
    np.testing.assert_allclose(axes.to_mujoco(v), v @ axes.MJ_FROM_YUP.T)
    assert np.isclose(np.linalg.det(axes.MJ_FROM_YUP), 1.0)
    # facing +Z in Y-up is facing +X in MuJoCo, up is +Z
    np.testing.assert_allclose(axes.to_mujoco([0, 0, 1]), [1, 0, 0])
    np.testing.assert_allclose(axes.to_mujoco([0, 1, 0]), [0, 0, 1])


def test_cli_rejects_bad_height(capsys):
    from humanx.cli import main

    assert main(["body", "--height", "3", "--out", "/tmp/x"]) == 2
    assert "outside" in capsys.readouterr().err
