"""Tracking policy: spec, rewards, actor placement, env, AMP discriminator."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest
import torch

from humanx import axes
from humanx.cli import MODELS_DIR
from humanx.data.clip import ACTOR, REACTOR
from humanx.policy import rewards as R
from humanx.policy.actor_pose import ActorPlacer
from humanx.policy.amp import AMPTrainer
from humanx.policy.env import WALK_ARRIVED, WALK_GAP, WALK_TARGET, EnvConfig, TrackingEnv
from humanx.policy.obs import build_obs
from humanx.policy.reference import build_reference_set, qpos_from_page, synthetic_clips
from humanx.policy.spec import load_spec, spec_to_json

SKELETON = json.loads((MODELS_DIR / "skeleton.json").read_text())


@pytest.fixture(scope="module")
def clips():
    return synthetic_clips(3, 60, seed=1)


@pytest.fixture(scope="module")
def refs(model, spec, clips):
    return build_reference_set(model, spec, clips)


def make_env(spec, refs, **kw):
    return TrackingEnv(spec, refs, EnvConfig(**{"num_envs": 4, **kw}))


# --- spec --------------------------------------------------------------------
def test_spec_reads_rates_and_gains_from_the_model_files(spec, model):
    assert spec.fps == SKELETON["fps"] == 30
    assert spec.sim_timestep == pytest.approx(model.opt.timestep)
    assert spec.substeps * spec.sim_timestep * spec.fps == pytest.approx(1.0)
    by_name = {j["name"]: j for j in SKELETON["joints"]}
    for a, name in enumerate(spec.actuator_names):
        joint, axis = name.rsplit("_", 1)
        entry = by_name[joint]
        assert spec.kp[a] == pytest.approx(entry["kp"], rel=1e-5)
        assert spec.kd[a] == pytest.approx(entry["kd"], rel=1e-5)
        assert spec.default_target[a] == pytest.approx(entry["default"]["xyz".index(axis)])


def test_spec_json_layout_is_contiguous_and_complete(spec):
    js = json.loads(json.dumps(spec_to_json(spec)))
    layout = js["observation"]["layout"]
    assert layout[0]["start"] == 0
    for prev, cur in zip(layout, layout[1:]):
        assert cur["start"] == prev["stop"]
        assert cur["stop"] - cur["start"] == int(np.prod(cur["shape"]))
    assert layout[-1]["stop"] == js["observation"]["size"] == spec.obs_dim
    assert js["substeps"] * js["sim_timestep"] * js["control_hz"] == pytest.approx(1.0)
    assert len(js["action"]["actuators"]) == len(js["action"]["kp"]) == 63


def test_spec_names_the_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        load_spec(tmp_path / "nope.xml")


def test_actions_are_clipped_residuals_on_the_given_base(spec):
    base = np.clip(spec.default_target + 0.1, spec.ctrl_range[:, 0], spec.ctrl_range[:, 1])
    assert np.allclose(spec.actions_to_ctrl(np.zeros(63), base), base)
    one = spec.actions_to_ctrl(np.eye(63)[5], base)
    assert one[5] == pytest.approx(min(base[5] + spec.action_scale, spec.ctrl_range[5, 1]))
    assert np.allclose(np.delete(one, 5), np.delete(base, 5))
    big = spec.actions_to_ctrl(np.full(63, 100.0), base)
    assert np.allclose(big, spec.ctrl_range[:, 1])


def test_the_base_leads_a_moving_reference_by_kd_over_kp_times_its_velocity_capped(spec):
    q = spec.default_target
    assert np.array_equal(spec.pd_base(q, q), q)  # a still reference is its own target
    step = np.zeros_like(q)
    step[3], step[4] = 0.01, 1.0  # 0.3 rad/s, and a 30 rad/s jump
    led = spec.pd_base(q, q + step)
    assert led[3] - q[3] == pytest.approx(spec.kd[3] / spec.kp[3] * 0.01 * spec.fps)
    assert led[4] - q[4] == pytest.approx(spec.lead_max)
    assert np.array_equal(np.delete(led, [3, 4]), np.delete(q, [3, 4]))
    unled = dataclasses.replace(spec, lead_max=0.0)  # a policy from before the lead (no lead_max in its sidecar)
    assert np.array_equal(unled.pd_base(q, q + step), q)


# --- rewards -------------------------------------------------------------------
def test_actor_weight_is_zero_when_plan_equals_capture_and_grows_with_mismatch(refs):
    plan = refs.actor[None, :4]
    assert R.actor_weight(plan, plan.copy())[0] == pytest.approx(0.0, abs=1e-12)
    ws = []
    for shift in (0.05, 0.2, 0.5, 1.0):
        real = plan.copy()
        real[..., 13:, :] += shift * np.array([0.0, 0.0, 1.0])  # collars, head and arms rise
        ws.append(R.actor_weight(plan, real)[0])
    assert 0.0 < ws[0] < ws[1] < ws[2] < ws[3] <= 1.0
    # an actor taken from elsewhere in the data (a mismatched capture) is a large w
    other = refs.actor[None, 100:104] + np.array([1.0, 0.5, 0.0])
    assert R.actor_weight(plan, other)[0] > ws[1]


def test_root_reward_is_flat_beyond_radius_and_lower_when_closer():
    actor = np.zeros((1, 3))
    d = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 3.0])
    r = np.array([R.root_proximity(np.array([[x, 0.0, 0.9]]), actor)[0] for x in d])
    assert r[0] == pytest.approx(-1.0)
    assert np.all(np.diff(r[:5]) > 0)
    assert np.allclose(r[4:], 0.0)


def test_default_reward_is_half_at_the_standing_pose_and_drops_away_from_it(spec, refs):
    env = make_env(spec, refs)
    x_bar = env.default_ground
    assert R.default_pose(x_bar[None], x_bar)[0] == pytest.approx(0.5)
    bent = x_bar.copy()
    bent[16:] += np.array([0.0, 0.0, 0.1])
    assert R.default_pose(bent[None], x_bar)[0] < 0.5


def test_default_reward_is_half_for_a_simulated_stand_anywhere_facing_anywhere(model, spec):
    still = build_reference_set(model, spec, synthetic_clips(3, 10, seed=4, motion=0.0))
    env = make_env(spec, still, num_envs=3)
    st = env._gather()
    assert len(set(np.round(env.refs.qpos[env.frame, 3], 3))) > 1  # the three stand at different headings
    r = R.default_pose(env._ground_local(st["pos"], st["rot"]), env.default_ground)
    assert np.allclose(r, 0.5, atol=1e-6)


def test_imitation_is_one_on_perfect_tracking_and_lower_otherwise(refs):
    f = slice(10, 12)
    args = (refs.pos[f], refs.rot[f], refs.vel[f], refs.angvel[f])
    assert np.allclose(R.imitation(*args, *args), 1.0)
    off = (refs.pos[f] + 0.05, refs.rot[f], refs.vel[f] + 0.5, refs.angvel[f])
    assert np.all(R.imitation(*off, *args) < 1.0)


def test_total_mixes_phc_and_safe_terms_by_w():
    ones = np.ones(1)
    r_g, r_amp, r_e, r_d, r_r = 0.8 * ones, 0.6 * ones, -0.01 * ones, 0.4 * ones, -0.5 * ones
    assert R.total(0 * ones, r_g, r_amp, r_e, r_d, r_r)[0] == pytest.approx(0.5 * 0.8 + 0.5 * 0.6 - 0.01)
    assert R.total(ones, r_g, r_amp, r_e, r_d, r_r)[0] == pytest.approx(0.4 - 0.5)


# --- reference / axes -------------------------------------------------------------
def test_reference_round_trips_through_the_mujoco_frame(model, spec, clips, refs):
    """qpos built from the clip's Y-up angles puts the MJCF bodies on the clip's joints."""
    d = mujoco.MjData(model)
    ids = [model.body(n).id for n in spec.joint_names]
    for f in (0, 33, 100, 170):
        d.qpos[:] = refs.qpos[f]
        mujoco.mj_kinematics(model, d)
        c, t = divmod(f, 60)
        assert np.allclose(axes.from_mujoco(d.xpos[ids]), clips[c].positions[t, REACTOR], atol=1e-5)
        assert np.allclose(refs.actor[f], axes.to_mujoco(clips[c].positions[t, ACTOR]), atol=1e-6)


def test_the_pages_reference_frames_become_the_qpos_that_puts_the_bodies_on_the_joints(model, spec, clips):
    """qpos_from_page reads the layout the page sends the physics (Y-up root, quaternion w first, hinge angles in
    skeleton.json's dofs order), as recorded streams hold it."""
    from scipy.spatial.transform import Rotation

    dofs = [d for j in json.loads((MODELS_DIR / "skeleton.json").read_text())["joints"] for d in j.get("dofs", [])]
    c = clips[0]
    quat = Rotation.from_matrix(c.root_rot[:, REACTOR].astype(np.float64)).as_quat()[:, [3, 0, 1, 2]]
    frames = np.concatenate([c.root_pos[:, REACTOR], quat, c.angles[:, REACTOR, 1:].reshape(c.frames, -1)], 1)
    qpos = qpos_from_page(model, dofs, frames)
    d, ids = mujoco.MjData(model), [model.body(n).id for n in spec.joint_names]
    for t in (0, 31, 59):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, d)
        assert np.allclose(axes.from_mujoco(d.xpos[ids]), c.positions[t, REACTOR], atol=1e-5)


def test_a_shorter_reactor_is_retargeted_by_angles_with_its_feet_on_the_floor(model, spec):
    """Same angles and floor path at 1.60 m: the 1.70 m sim body takes the same joints (pelvis raised)."""
    short = build_reference_set(model, spec, synthetic_clips(1, 10, seed=2, height=1.60))
    tall = build_reference_set(model, spec, synthetic_clips(1, 10, seed=2, height=1.70))
    assert np.allclose(short.pos, tall.pos, atol=1e-5)
    assert np.allclose(short.qpos, tall.qpos, atol=1e-5)


# --- actor placement -------------------------------------------------------------
def test_actor_bodies_of_a_turned_rest_pose_take_the_rigid_rotation(model):
    placer = ActorPlacer(model, SKELETON)
    rest = axes.to_mujoco(np.array([j["rest"] for j in SKELETON["joints"]]))
    yaw = 2.0
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    joints = (rest @ rz.T + np.array([0.3, -1.0, 0.0]))[None]
    pos, quat = placer.place(joints)
    expect = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    assert np.allclose(np.abs(quat[0] @ expect), 1.0, atol=1e-9)
    assert np.allclose(pos[0, :22], joints[0])


def test_env_places_actor_mocap_bodies_at_the_captured_joints(spec, refs, model):
    env = make_env(spec, refs, actor_noise=0.02, mismatch_prob=0.5)
    env.step(np.zeros((4, 63)))
    names = [j["actor_body"] for j in SKELETON["joints"]]
    wrists = [h["parent"] for h in SKELETON["hands"].values()]
    hands = [h["actor_body"] for h in SKELETON["hands"].values()]
    for i, d in enumerate(env.datas):
        assert np.allclose(d.xpos[[model.body(n).id for n in names]], env.real_hist[i, -1], atol=1e-9)
        wrist_pos = env.real_hist[i, -1][[spec.joint_names.index(w) for w in wrists]]
        assert np.allclose(d.xpos[[model.body(h).id for h in hands]], wrist_pos, atol=1e-9)
        # bones point where the captured bones point: the elbow body's capsule axis aims at the wrist
        elbow = model.body("actor_left_elbow").id
        bone = env.real_hist[i, -1, spec.joint_names.index("left_wrist")] - env.real_hist[i, -1, spec.joint_names.index("left_elbow")]
        rest_bone = axes.to_mujoco(np.array(SKELETON["joints"][20]["offset"]))
        world = d.xmat[elbow].reshape(3, 3) @ rest_bone
        assert np.allclose(world / np.linalg.norm(world), bone / np.linalg.norm(bone), atol=1e-9)


# --- env ---------------------------------------------------------------------------
def test_env_shapes_and_determinism(spec, refs):
    a, b = make_env(spec, refs, seed=3), make_env(spec, refs, seed=3)
    rng = np.random.default_rng(0)
    assert a.observe().shape == (4, spec.obs_dim)
    for _ in range(5):
        act = rng.normal(size=(4, 63))
        oa, ra, ta, toa, _ = a.step(act)
        ob, rb, tb, tob, _ = b.step(act)
        assert oa.shape == (4, spec.obs_dim) and ra.shape == (4,) and ta.shape == toa.shape == (4,)
        assert np.all(np.isfinite(oa))
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(ta, tb)


def test_observation_does_not_change_when_the_scene_turns(model, spec):
    """Same motion at two world headings and places: identical observations (heading frame)."""
    base = synthetic_clips(1, 30, seed=5)[0]
    turned = synthetic_clips(1, 30, seed=5)[0]
    yaw = 1.3
    ry = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]], dtype=np.float32)
    shift = np.array([2.0, 0.0, -1.0], dtype=np.float32)
    turned.positions = turned.positions @ ry.T + shift
    turned.root_pos = turned.root_pos @ ry.T + shift
    turned.root_rot = ry @ turned.root_rot
    obs = []
    for clip in (base, turned):
        env = TrackingEnv(spec, build_reference_set(model, spec, [clip]), EnvConfig(num_envs=2, actor_noise=0.0, mismatch_prob=0.0, assist=0.0, seed=7))
        env.step(np.zeros((2, 63)))
        obs.append(env.step(np.zeros((2, 63)))[0])
    assert np.allclose(obs[0], obs[1], atol=2e-3)


def test_an_actor_beyond_reach_is_observed_at_its_edge(spec):
    """actor_reach: both actor windows move together until y_real's centroid is `radius` off; nearer ones stay put."""
    reach = dataclasses.replace(spec, actor_reach=3.0)
    rng = np.random.default_rng(3)
    n, t, k = 4, spec.actor_window, len(spec.actor_key_joints)
    feat = rng.normal(size=(n, spec.self_dim))
    root = np.concatenate([rng.normal(size=(n, 2)), np.full((n, 1), 0.9)], axis=1)
    yaw = rng.uniform(-np.pi, np.pi, n)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw), 1
    ref = root[:, None, None] + rng.normal(0, 0.3, (n, len(spec.ref_offsets), 22, 3))
    near = root[:, None, None] + np.array([1.0, 0.5, 0.0]) + rng.normal(0, 0.2, (n, t, k, 3))
    plan = near + rng.normal(0, 0.1, near.shape)

    def actor(o):  # (plan, real) as observed: local, (n, t, k, 3)
        a = o[:, reach.slices["actor_plan"].start:reach.slices["actor_real"].stop].reshape(n, 2, t, k, 3)
        return a[:, 0], a[:, 1]

    o_near = build_obs(reach, feat, root, rot, ref, plan, near)
    assert np.array_equal(o_near, build_obs(spec, feat, root, rot, ref, plan, near))  # within reach: as without
    away = np.array([20.0, -12.0, 0.0])
    o20 = build_obs(reach, feat, root, rot, ref, plan + away, near + away)
    further = np.zeros((n, 1, 1, 3))  # on along the line from the pelvis through y_real's centroid
    further[:, 0, 0, :2] = (near + away)[:, -1, :, :2].mean(axis=1) - root[:, :2]
    o40 = build_obs(reach, feat, root, rot, ref, plan + away + further, near + away + further)
    assert np.allclose(o20, o40, atol=1e-4)  # past the edge it no longer matters how far
    p20, r20 = actor(o20)
    assert np.allclose(np.linalg.norm(r20[:, -1, :, :2].mean(axis=1), axis=1), 3.0, atol=1e-4)
    assert np.allclose(p20 - r20, actor(o_near)[0] - actor(o_near)[1], atol=1e-4)  # ŷ - y_real kept
    span = slice(0, reach.slices["actor_plan"].start)
    assert np.array_equal(o20[:, span], o_near[:, span])  # the rest of the observation untouched
    far = build_obs(spec, feat, root, rot, ref, plan + away, near + away)
    assert np.abs(far - o20).max() > 10  # without it the actor is seen 20 m off: the test can fail


def test_root_assist_keeps_the_reactor_near_its_reference(spec, refs):
    dist = {}
    for assist in (0.0, 1.0):
        env = make_env(spec, refs, assist=assist, mismatch_prob=0.0, max_root_dist=10.0, fall_head_frac=0.0, seed=2)
        errs = []
        for _ in range(45):
            env.step(np.random.default_rng(1).normal(0, 1.0, (4, 63)))
            pelvis = np.stack([d.xpos[env.pelvis] for d in env.datas])
            errs.append(np.linalg.norm(pelvis - refs.pos[env.frame, 0], axis=-1).mean())
        dist[assist] = np.mean(errs)
    assert dist[1.0] < 0.5 * dist[0.0]


def test_a_fallen_reactor_terminates(spec, refs):
    env = make_env(spec, refs, assist=0.0)
    for d in env.datas:
        d.qpos[2] = 0.2  # lying on the floor: pelvis low, body turned 90 deg about the lateral axis
        d.qpos[3:7] = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]
        mujoco.mj_forward(env.model, d)
    _, reward, terminated, _, _ = env.step(np.zeros((4, 63)))
    assert np.all(terminated)
    assert np.all(env.steps == 0)  # and was reset


def test_mismatched_capture_raises_w(spec, refs):
    clean = make_env(spec, refs, actor_noise=0.0, mismatch_prob=0.0)
    wrong = make_env(spec, refs, actor_noise=0.0, mismatch_prob=1.0)
    assert clean.step(np.zeros((4, 63)))[4]["w"] == pytest.approx(0.0, abs=1e-9)
    assert wrong.step(np.zeros((4, 63)))[4]["w"] > 0.02


def test_a_walk_in_brings_the_captured_actor_to_its_gap_from_the_body_and_the_plan_with_it(model, spec):
    refs = build_reference_set(model, spec, synthetic_clips(2, 3000, seed=2))  # long enough to start anywhere
    env = make_env(spec, refs, actor_noise=0.0, mismatch_prob=0.0, actor_collisions=False, walk_in_prob=1.0,
                   walk_in_within=0.0, walk_in_speed=2.0, walk_in_gap=0.3, episode_frames=1000)
    gap, target = env.walk_in[:, WALK_GAP].copy(), None
    start = np.linalg.norm(env.real_hist[:, -1, 0, :2] - np.stack([d.xpos[env.pelvis, :2] for d in env.datas]), axis=1)
    closest = start.copy()
    for _ in range(45):
        _, _, _, _, terms = env.step(np.zeros((4, 63)))
        if target is None:
            target = env.walk_in[:, WALK_TARGET].copy()
        closest = np.minimum(closest, np.linalg.norm(env.real_hist[:, -1, 0, :2] - target, axis=1))
        assert terms["w"] == pytest.approx(0.0, abs=1e-9)  # ŷ walks in too: the page's planner sees the actor
    assert np.all(env.steps == 45)  # no episode ended: a shoved body is not off its reference
    assert np.all(start > gap + 0.3)
    assert np.all(env.walk_in[:, WALK_ARRIVED] >= 0)  # every actor arrived
    np.testing.assert_allclose(closest, gap, atol=0.02)


# --- AMP -----------------------------------------------------------------------------
@pytest.fixture
def one_torch_thread():
    """Small nets on a shared 2-core box: a second intra-op thread only spins (20x slower here)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_amp_discriminator_learns_separable_data(one_torch_thread):
    rng = np.random.default_rng(0)
    ref = rng.normal(1.0, 0.5, (512, 8))
    pol = rng.normal(-1.0, 0.5, (512, 8))
    amp = AMPTrainer(8, lr=1e-3, seed=0)
    first = amp.update(ref, pol, epochs=1, batch=128)
    for _ in range(5):
        last = amp.update(ref, pol, epochs=1, batch=128)
    assert last < 0.5 * first
    assert amp.reward(ref).mean() > 0.5 > amp.reward(pol).mean()
