"""The procedural interaction generator: validity, physical sanity and that reactions answer their cues."""

from __future__ import annotations

import json

import numpy as np
import pytest

from humanx.body import forward_kinematics, make_skeleton
from humanx.cli import main
from humanx.data import load_clips
from humanx.data.procedural import KINDS, generate_clip, preset_prompts
from humanx.data.procedural.dataset import SPLITS
from humanx.data.procedural.motion import zero_moment_point

SEEDS = range(6)
CONTACT_KINDS = {"hug"}  # torsos may touch only here


@pytest.fixture(scope="module")
def clips():
    return {k: [generate_clip(k, s) for s in SEEDS] for k in KINDS}


def _j(clip, name):
    return make_skeleton(clip.heights[0]).index(name)


def test_deterministic_by_seed():
    for k in KINDS:
        a, b, c = generate_clip(k, 7), generate_clip(k, 7), generate_clip(k, 8)
        assert np.array_equal(a.positions, b.positions) and a.texts == b.texts
        assert a.positions.shape != c.positions.shape or not np.allclose(a.positions, c.positions)


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown interaction kind"):
        generate_clip("juggle", 0)


def test_clips_are_valid(clips):
    for k, cs in clips.items():
        for c in cs:
            T = c.frames
            assert 120 <= T <= 240, (k, T)
            assert c.positions.shape == (T, 2, 22, 3) and c.angles.shape == (T, 2, 22, 3)
            assert c.root_pos.shape == (T, 2, 3) and c.root_rot.shape == (T, 2, 3, 3)
            assert np.all(np.isfinite(c.angles)) and np.all(np.isfinite(c.root_rot))
            for p in range(2):
                sk = make_skeleton(c.heights[p])
                assert 1.5 <= sk.height <= 1.95
                lim = sk.limits[1:].astype(np.float32)
                a = c.angles[:, p, 1:]
                assert np.all(a >= lim[..., 0] - 1e-5) and np.all(a <= lim[..., 1] + 1e-5), k
                # the root rotation is a rotation and the pelvis is where the root says
                r = c.root_rot[:, p].astype(np.float64)
                assert np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=1e-5)
                assert np.allclose(c.positions[:, p, 0], c.root_pos[:, p], atol=1e-5)


def test_feet_on_floor_and_no_sliding(clips):
    for k, cs in clips.items():
        for c in cs:
            for p in range(2):
                sk = make_skeleton(c.heights[p])
                feet = c.positions[:, p, sk.indices(["left_ankle", "right_ankle", "left_foot", "right_foot"])]
                lowest = feet[..., 1].min(-1)
                # some part of a foot is on the floor in every frame: no floating, no sinking
                assert lowest.min() > -0.01 and lowest.max() < 0.04, (k, lowest.min(), lowest.max())
                for j in sk.indices(["left_ankle", "right_ankle"]):
                    y = c.positions[:, p, j, 1]
                    planted = y < sk.rest[j, 1] + 0.01
                    both = planted[1:] & planted[:-1]
                    step = np.linalg.norm(np.diff(c.positions[:, p, j][:, [0, 2]], axis=0), axis=-1)
                    assert both.sum() > 20
                    assert step[both].max() <= 0.01, (k, c.meta["seed"], step[both].max())


def test_bodies_do_not_interpenetrate(clips):
    for k, cs in clips.items():
        if k in CONTACT_KINDS:
            continue
        for c in cs:
            for name in ("pelvis", "spine3"):
                j = _j(c, name)
                d = np.linalg.norm(c.positions[:, 0, j] - c.positions[:, 1, j], axis=-1)
                assert d.min() > 0.3, (k, c.meta["seed"], name, d.min())


def test_response_delay_and_texts(clips):
    for cs in clips.values():
        for c in cs:
            assert len(c.texts) >= 3 and len(set(c.texts)) == len(c.texts)
            if "cue_frame" not in c.meta:
                continue
            delay = (c.meta["response_frame"] - c.meta["cue_frame"]) / 30
            assert 0.15 <= delay <= 0.5 and delay == pytest.approx(c.meta["delay_s"])
            assert 0 < c.meta["cue_frame"] < c.frames


def test_preset_prompt_table_covers_every_kind():
    table = preset_prompts()
    assert set(table) == set(KINDS) and len(KINDS) >= 5
    for k, v in table.items():
        assert len(v["imperative"]) >= 3 and len(v["description"]) >= 3, k


def _after_response(c, values):
    return values[c.meta["response_frame"] :]


def test_handshake_hands_meet(clips):
    for c in clips["handshake"]:
        w = _j(c, "right_wrist")
        d = np.linalg.norm(c.positions[:, 0, w] - c.positions[:, 1, w], axis=-1)
        assert _after_response(c, d).min() < 0.12, (c.meta["seed"], d.min())
        assert d[: c.meta["response_frame"]].min() > 0.3  # they were not already touching


def test_wave_back_raises_the_wrist_above_the_head(clips):
    for c in clips["wave"]:
        side = c.meta["hand"]
        lift = c.positions[:, 1, _j(c, f"{side}_wrist"), 1] - c.positions[:, 1, _j(c, "head"), 1]
        assert lift[: c.meta["response_frame"]].max() < 0  # not before the reaction
        assert _after_response(c, lift).max() > 0.1


def test_high_five_palms_meet_above_the_shoulder(clips):
    for c in clips["high_five"]:
        side = c.meta["hand"]
        w, s = _j(c, f"{side}_wrist"), _j(c, f"{side}_shoulder")
        d = np.linalg.norm(c.positions[:, 0, w] - c.positions[:, 1, w], axis=-1)
        f = int(np.argmin(d))
        assert d[f] < 0.12 and f > c.meta["response_frame"], (c.meta["seed"], d[f])
        assert np.all(c.positions[f, :, w, 1] > c.positions[f, :, s, 1])


def test_push_knocks_the_reactor_back_and_it_recovers(clips):
    for c in clips["push"]:
        f = c.meta["response_frame"]
        pel = c.positions[:, 1, 0][:, [0, 2]]
        away = pel[f] - c.positions[f, 0, 0][[0, 2]]
        away /= np.linalg.norm(away)
        back = (pel - pel[f]) @ away
        assert back[:f].max() < 0.05  # no reaction before the response onset
        peak = back.max()
        assert peak >= 0.15, (c.meta["seed"], peak)
        assert back[-1] < peak - 0.05  # steps back in
        # standing still and upright at the end
        assert np.linalg.norm(pel[-1] - pel[-6]) < 0.02
        head = c.positions[-1, 1, _j(c, "head")]
        assert np.linalg.norm((head - c.positions[-1, 1, 0])[[0, 2]]) < 0.12


def test_bow_back_bends_forward(clips):
    for c in clips["bow"]:
        f = c.meta["response_frame"]
        for p, start in ((0, c.meta["cue_frame"]), (1, f)):
            up = c.positions[:, p, _j(c, "head"), 1] - c.positions[:, p, 0, 1]
            assert up[:start].min() > 0.9 * up[0]
            assert up[start:].min() < 0.88 * up[0]


def test_cli_tiny_dataset(tmp_path, capsys):
    out = tmp_path / "proc"
    assert main(["data", "--out", str(out), "--hours", "0.02", "--seed", "3", "--workers", "1"]) == 0
    assert "SYNTHETIC" in capsys.readouterr().out
    info = json.loads((out / "info.json").read_text())
    assert info["synthetic"] is True and "not motion capture" in info["what"].lower()
    assert info["hours"] >= 0.02 and info["kinds"] == list(KINDS)
    seeds = {}
    for split in SPLITS:
        cs = load_clips(out / f"{split}.npz")
        assert {c.kind for c in cs} == set(KINDS), split  # every kind in every split
        assert all(c.meta["split"] == split for c in cs)
        seeds[split] = {(c.kind, c.meta["seed"]) for c in cs}
        assert info["splits"][split]["clips"] == len(cs)
    assert not (seeds["train"] & seeds["test"]) and not (seeds["train"] & seeds["val"])
    assert not (seeds["val"] & seeds["test"])


def test_cli_rejects_bad_hours(capsys):
    assert main(["data", "--out", "/nonexistent", "--hours", "0"]) == 2
    assert "--hours" in capsys.readouterr().err


def _facing(c, p, f):
    fwd = c.root_rot[f, p] @ np.array([0.0, 0.0, 1.0], dtype=np.float32)
    return np.arctan2(fwd[0], fwd[2])


def _angle_to(c, p, f, point):
    d = point - c.positions[f, p, 0]
    return abs((np.arctan2(d[0], d[2]) - _facing(c, p, f) + np.pi) % (2 * np.pi) - np.pi)


def test_hug_arms_go_around_the_other(clips):
    for c in clips["hug"]:
        s3 = _j(c, "spine3")
        chest = np.linalg.norm((c.positions[:, 0, s3] - c.positions[:, 1, s3])[:, [0, 2]], axis=-1)
        f = int(np.argmin(chest))
        assert chest[f] < 0.3 and f > c.meta["response_frame"], (c.meta["seed"], chest[f])
        assert np.linalg.norm(c.positions[f, 0, 0] - c.positions[f, 1, 0]) > 0.15  # close, not inside each other
        for p in range(2):
            for w in ("left_wrist", "right_wrist"):
                # the hands are behind the other's back: farther from me than the other's chest is
                me, other = c.positions[f, p, s3], c.positions[f, 1 - p, s3]
                u = (other - me)[[0, 2]] / np.linalg.norm((other - me)[[0, 2]])
                depth = (c.positions[f, p, _j(c, w)] - other)[[0, 2]] @ u
                assert depth > 0.0, (c.meta["seed"], p, w, depth)


def test_punch_is_dodged_or_blocked(clips):
    for c in clips["punch"]:
        head = c.positions[:, 1, _j(c, "head")]
        for w in ("left_wrist", "right_wrist"):
            d = np.linalg.norm(c.positions[:, 0, _j(c, w)] - head, axis=-1)
            assert d.min() > 0.1, (c.meta["seed"], c.meta["variant"], d.min())
        f = c.meta["response_frame"]
        if c.meta["variant"] == "block":
            up = c.positions[f:, 1, _j(c, "left_wrist"), 1] - c.positions[f:, 1, _j(c, "neck"), 1]
            assert up.max() > 0.0  # the guard comes up to the face
        else:
            assert np.linalg.norm(head[f:] - head[f], axis=-1).max() > 0.1  # the head gets out of the way


def test_walk_at_makes_way(clips):
    for c in clips["walk_at"]:
        f = c.meta["response_frame"]
        moved = np.linalg.norm(c.positions[-1, 1, 0][[0, 2]] - c.positions[f, 1, 0][[0, 2]])
        assert moved > 0.3, (c.meta["seed"], moved)


def test_walk_past_turns_to_face(clips):
    for c in clips["walk_past"]:
        f = c.meta["response_frame"]
        turned = abs((_facing(c, 1, -1) - _facing(c, 1, f) + np.pi) % (2 * np.pi) - np.pi)
        assert turned > np.radians(40), (c.meta["seed"], np.degrees(turned))
        assert _angle_to(c, 1, -1, c.positions[-1, 0, 0]) < np.radians(45)


def test_beckon_brings_the_reactor_over(clips):
    for c in clips["beckon"]:
        d = np.linalg.norm(c.positions[:, 0, 0] - c.positions[:, 1, 0], axis=-1)
        assert d[-1] < d[0] - 0.6 and 0.6 < d[-1] < 1.4, (c.meta["seed"], d[0], d[-1])


def test_point_turns_the_reactor_toward_the_spot(clips):
    for c in clips["point"]:
        spot = np.array(c.meta["spot"], dtype=np.float32)
        f = c.meta["response_frame"]
        assert _angle_to(c, 1, -1, spot) < _angle_to(c, 1, f, spot) - np.radians(20)


def test_free_reactor_stays_put(clips):
    for c in clips["free"]:
        assert "cue_frame" not in c.meta
        pel = c.positions[:, 1, 0]
        assert np.linalg.norm(pel - pel[0], axis=-1).max() < 0.1
        moves = np.linalg.norm(c.positions[:, 0] - c.positions[0, 0], axis=-1).max()
        assert moves > 0.3  # while the actor does something


def test_dataset_does_not_depend_on_worker_count(tmp_path):
    from humanx.data.procedural.dataset import build_dataset

    build_dataset(tmp_path / "one", 0.02, seed=5, workers=1, progress=False)
    build_dataset(tmp_path / "two", 0.02, seed=5, workers=2, progress=False)
    for split in SPLITS:
        a, b = load_clips(tmp_path / "one" / f"{split}.npz"), load_clips(tmp_path / "two" / f"{split}.npz")
        assert [c.meta for c in a] == [c.meta for c in b]
        assert all(np.array_equal(x.positions, y.positions) for x, y in zip(a, b, strict=True))


def test_motion_has_no_pops(clips):
    """No joint turns faster than 0.8 rad or moves more than 0.35 m in one frame (24 rad/s, 10 m/s)."""
    for k, cs in clips.items():
        for c in cs:
            assert np.abs(np.diff(c.angles, axis=0)).max() < 0.8, (k, c.meta["seed"])
            assert np.linalg.norm(np.diff(c.positions, axis=0), axis=-1).max() < 0.35, (k, c.meta["seed"])


def test_walking_bodies_balance_on_the_stance_foot(clips):
    """The whole body's zero-moment point (the centre of pressure the motion asks of the floor) lies at the stance
    ankle while the other foot swings. Median 0.03 m here; with the pelvis alone balanced (generator 1.2: the
    swing leg's momentum left out) it was 0.085 m, and with the former path (a smoothed mean of the feet) the
    pelvis alone implied 0.18 m, which a simulated body fell sideways from."""
    dist = []
    for k in ("walk_at", "walk_past", "handshake", "beckon", "hug"):
        for c in clips[k]:
            for p in range(2):
                sk = make_skeleton(c.heights[p])
                pos = c.positions[:, p].astype(np.float64)
                zmp = zero_moment_point(sk, pos)[2:-2, [0, 2]]  # the ends have one-sided accelerations
                ankles = sk.indices(["left_ankle", "right_ankle"])
                up = pos[2:-2, ankles, 1] > sk.rest[ankles[0], 1] + 0.01
                single = up.sum(1) == 1
                stance = np.where(up[:, 0], ankles[1], ankles[0])
                foot = pos[2:-2][np.arange(len(zmp)), stance][:, [0, 2]]
                dist.append(np.linalg.norm(zmp - foot, axis=-1)[single])
    d = np.concatenate(dist)
    assert len(d) > 1000 and np.median(d) < 0.05, (len(d), np.median(d))


def test_the_standing_pose_stands_as_wide_as_the_data(clips):
    # The page stands the reactor in the skeleton's default pose and starts the planner's history from it. 7 cm wider
    # than the data's stance (2 degrees of hip abduction), the planner drew the feet in over 15-20 s, a slide a planted
    # foot cannot follow: 4.4 stand-ups a minute with the actor idle, 2.0 at the data's width (session 35).
    sk = make_skeleton(1.7)
    la, ra = sk.index("left_ankle"), sk.index("right_ankle")
    pose, _ = forward_kinematics(sk, np.zeros(3), np.eye(3), sk.default_pose)
    standing = np.linalg.norm((pose[la] - pose[ra])[[0, 2]])
    data = [np.linalg.norm((c.positions[:, 1, la] - c.positions[:, 1, ra])[:, [0, 2]], axis=1).mean() for c in clips["idle"]]
    assert abs(standing - np.mean(data)) < 0.015, (standing, np.mean(data))
