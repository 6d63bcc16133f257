"""Reference streams recorded in the page, as references: which plan each control step follows, the pieces that
training distils on, and a clear error for a file that is not a stream."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from humanx.axes import from_mujoco
from humanx.cli import MODELS_DIR
from humanx.data.clip import REACTOR
from humanx.policy.reference import build_reference_set, qpos_from_clip, qpos_from_page, synthetic_clips
from humanx.policy.spec import load_spec
from humanx.policy.streams import (StreamError, load_stream, stream_clip, stream_pieces, stream_qpos, stream_timeline,
                                   stream_window)

FPS = 30.0


@pytest.fixture(scope="module")
def setup():
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    dofs = [d for j in json.loads((MODELS_DIR / "skeleton.json").read_text())["joints"] for d in j.get("dofs", [])]
    return spec, model, dofs


def page_frames(clip, dofs_count):
    quat = Rotation.from_matrix(clip.root_rot[:, REACTOR].astype(np.float64)).as_quat()[:, [3, 0, 1, 2]]
    frames = np.concatenate([clip.root_pos[:, REACTOR], quat, clip.angles[:, REACTOR, 1:].reshape(clip.frames, -1)], 1)
    assert frames.shape[1] == 7 + dofs_count
    return frames


def make_stream(dofs):
    """Two plans of 40 frames, the second sent 0.5 s after the first (it replaces the first's rest), and an actor
    trace at 20 Hz."""
    a, b = synthetic_clips(2, 40, seed=4)
    msgs = [{"type": "reference", "t0": 10.0, "data": page_frames(a, len(dofs)).ravel().tolist()},
            {"type": "actor-plan", "t0": 10.2, "data": []},
            {"type": "reference", "t0": 10.5, "data": page_frames(b, len(dofs)).ravel().tolist()}]
    trace = [{"t": 10.0 + k / 20, "actor": (a.positions[0, 0] + [0.01 * k, 0, 0]).tolist()} for k in range(40)]
    return {"dofs": dofs, "messages": msgs, "trace": trace}, a, b


def test_each_control_step_follows_the_latest_plan_that_has_started(setup, tmp_path):
    spec, model, dofs = setup
    stream, a, b = make_stream(dofs)
    q = stream_qpos(stream, model, FPS)
    qa, qb = qpos_from_page(model, dofs, page_frames(a, len(dofs))), qpos_from_page(model, dofs, page_frames(b, len(dofs)))
    assert len(q) == 15 + 40  # the first plan until 0.5 s, then all of the second
    assert np.allclose(q[:15], qa[:15]) and np.allclose(q[15:], qb)
    assert not np.allclose(q[15], qa[15])  # the second plan did replace the first

    path = tmp_path / "s.json"
    path.write_text(json.dumps(stream))
    clips, qpos = stream_pieces([str(path)], model, FPS, piece=20)
    assert [len(x) for x in qpos] == [20, 20]  # 55 frames: the 15-frame rest is under a second and left out
    assert np.allclose(np.concatenate(qpos), q[:40])
    # the actor is the trace's, interpolated to the control steps: 0.01 m per 1/20 s = 0.6 cm per step
    assert np.allclose(np.diff(clips[0].positions[:, 0, 0, 0]), 0.01 * 20 / FPS, atol=1e-6)

    refs = build_reference_set(model, spec, clips[:1] + a_clip(), [qpos[0], None])
    assert np.allclose(refs.qpos[:20], qpos[0])
    assert np.allclose(refs.qpos[20:], qpos_from_clip(model, spec, a_clip()[0]))
    for bad in ([qpos[0][:5], None], [qpos[0]]):  # a qpos shorter than its clip; fewer entries than clips
        with pytest.raises(ValueError, match="one qpos array per clip"):
            build_reference_set(model, spec, clips[:1] + a_clip(), bad)


def test_the_window_ahead_is_the_plan_queued_then_not_the_one_that_replaced_it(setup):
    """At step 10 the page's policy sees t+3 and t+9 in the first plan (the second only comes at step 15); at step 14
    likewise; from step 15 on the second plan's frames; past a plan's end its last frame, as the worker holds it."""
    spec, model, dofs = setup
    stream, a, b = make_stream(dofs)
    bodies = [model.body(n).id for n in spec.joint_names]
    q = stream_qpos(stream, model, FPS)
    qa = qpos_from_page(model, dofs, page_frames(a, len(dofs)))
    w = stream_window(stream, model, FPS, (3, 9), bodies, len(q))
    data = mujoco.MjData(model)

    def joints(qpos):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        return data.xpos[bodies]

    refs = build_reference_set(model, spec, [stream_clip(stream, len(q), FPS)], [q])
    for k, (fa, fb) in {10: (qa[13], qa[19]), 14: (qa[17], qa[23]), 15: (q[18], q[24]), 50: (q[53], q[54])}.items():
        assert np.allclose(w[k, 0], joints(fa), atol=1e-6) and np.allclose(w[k, 1], joints(fb), atol=1e-6)
    assert not np.allclose(w[10, 1], refs.pos[19], atol=1e-3)  # the stream's own frame there is the second plan's
    assert np.allclose(w[15:46, 1], refs.pos[24:55], atol=1e-5)


def test_pieces_end_before_the_first_stand_up(setup, tmp_path):
    """A stand-up at 1.5 s into the 55-frame stream: with until_standup 0.5 only its first second (30 frames) is
    cut into pieces (pieces stop where less than a second is left); a stream without a stand-up is kept whole."""
    _, model, dofs = setup
    stream = make_stream(dofs)[0]
    for r in stream["trace"]:
        r["resets"] = 2 if r["t"] >= 11.5 - 1e-9 else 1
    path = tmp_path / "s.json"
    path.write_text(json.dumps(stream))
    q = stream_qpos(stream, model, FPS)
    _, qpos = stream_pieces([str(path)], model, FPS, piece=20, until_standup=0.5)
    assert [len(x) for x in qpos] == [20] and np.allclose(qpos[0], q[:20])  # the 10-frame rest is under a second
    _, qpos = stream_pieces([str(path)], model, FPS, piece=20)
    assert [len(x) for x in qpos] == [20, 20]  # all 55 frames without the cut
    for r in stream["trace"]:
        r["resets"] = 1
    path.write_text(json.dumps(stream))
    _, qpos = stream_pieces([str(path)], model, FPS, piece=20, until_standup=0.5)
    assert [len(x) for x in qpos] == [20, 20]


def a_clip():
    return synthetic_clips(1, 30, seed=5)


def test_a_file_that_is_not_a_stream_is_named(setup, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"messages": [], "trace": [], "dofs": []}))
    with pytest.raises(StreamError, match="bad.json"):
        load_stream(bad)
    with pytest.raises(StreamError, match="missing.json"):
        load_stream(tmp_path / "missing.json")


def test_training_references_take_the_streams_pieces_as_often_as_configured(setup, tmp_path):
    from humanx.data.clip import save_clips
    from humanx.data.clip import DataError
    from humanx.policy.train import PolicyTrainConfig, load_reference_set

    spec, _, dofs = setup
    data, stream_path = tmp_path / "clips.npz", tmp_path / "s.json"
    save_clips(data, synthetic_clips(3, 60, seed=3))
    stream_path.write_text(json.dumps(make_stream(dofs)[0]))
    cfg = PolicyTrainConfig(data=str(data), page_streams=[str(stream_path)], stream_piece=20, stream_copies=2)
    refs = load_reference_set(cfg, spec)
    assert refs.clips == 3 + 2 * 2 and list(refs.lengths[3:]) == [20] * 4
    cfg.page_streams = [str(tmp_path / "nope.json")]
    with pytest.raises(DataError, match="nope.json"):
        load_reference_set(cfg, spec)


def test_the_timeline_shows_a_body_walking_off_a_still_reference(setup):
    """The recorded body (the trace) walks away at 0.3 m/s from a reference that stands, the actor 1 m off the body's
    start, a stand-up after 2 s: the rows give the speeds, the gap growing by 0.3 m a second, the actor's nearest
    approach and the stand-up, each in its own window."""
    spec, model, dofs = setup
    (a,) = synthetic_clips(1, 40, seed=4)
    still = np.repeat(page_frames(a, len(dofs))[:1], 120, 0)  # 4 s of the first frame
    q = qpos_from_page(model, dofs, still)
    data = mujoco.MjData(model)
    data.qpos[:] = q[0]
    mujoco.mj_kinematics(model, data)
    pelvis_yup = from_mujoco(data.xpos[model.body("pelvis").id])
    trace = []
    for k in range(80):  # 20 Hz for 4 s
        body = np.tile(pelvis_yup + [0.3 * k / 20, 0, 0], (22, 1))
        trace.append({"t": 5.0 + k / 20, "reactor": body.tolist(), "actor": np.tile(pelvis_yup + [0, 0, 1.0], (22, 1)).tolist(),
                      "resets": 3 + (k >= 40)})
    stream = {"dofs": dofs, "messages": [{"type": "reference", "t0": 5.0, "data": still.ravel().tolist()}], "trace": trace}
    rows = stream_timeline(stream, model, FPS)
    assert [r["t"] for r in rows] == [0.0, 1.0, 2.0, 3.0]
    for i, r in enumerate(rows):
        assert r["ref_speed"] < 1e-6 and abs(r["ref_ankle_up"]) < 1e-6
        assert r["body_speed"] == pytest.approx(0.3, abs=1e-6)
        assert r["body_ref"] == pytest.approx(0.3 * (i + 1 - 1 / 20), abs=1e-6)  # the window's last sample
        assert r["actor"] == pytest.approx(np.hypot(1.0, 0.3 * i), abs=1e-6)  # its first sample
    assert [r["standups"] for r in rows] == [0, 0, 1, 1]
    assert all(r["ref_foot_slide"] == 0.0 for r in rows)  # a still reference's feet stay put


def test_the_timeline_shows_a_reference_whose_planted_foot_slides(setup):
    """A reference standing 2 s, then the same frame sliding over the floor at 0.3 m/s for 2 s (feet and all, as a plan
    that comes to a displaced body moves a planted foot): no slide in the first two windows, every frame of the last."""
    spec, model, dofs = setup
    (a,) = synthetic_clips(1, 40, seed=4)
    frames = np.repeat(page_frames(a, len(dofs))[:1], 120, 0)
    frames[60:, 2] += 0.3 * np.arange(60) / FPS  # Y-up z: over the floor
    trace = [{"t": 5.0 + k / 20, "reactor": [[0.0, 0.9, 0.0]] * 22, "actor": [[0.0, 0.9, 2.0]] * 22, "resets": 0}
             for k in range(80)]
    stream = {"dofs": dofs, "messages": [{"type": "reference", "t0": 5.0, "data": frames.ravel().tolist()}], "trace": trace}
    slide = [r["ref_foot_slide"] for r in stream_timeline(stream, model, FPS)]
    assert slide[:2] == [0.0, 0.0] and slide[3] == 1.0 and 0.0 < slide[2] <= 1.0


def test_the_timeline_shows_plan_take_overs_that_move_a_planted_foot(setup):
    """Three still plans, each taking over 1 s after the one before: the second stands 3 cm beside the first (a plan
    re-anchored to a displaced body moves its feet with it), the third where the second stood. The take-over rows:
    none in the first window, a moved foot in the second, none moved in the third."""
    spec, model, dofs = setup
    (a,) = synthetic_clips(1, 40, seed=4)
    still = np.repeat(page_frames(a, len(dofs))[:1], 60, 0)
    beside = still.copy()
    beside[:, 0] += 0.03  # Y-up x: over the floor
    trace = [{"t": 5.0 + k / 20, "reactor": [[0.0, 0.9, 0.0]] * 22, "actor": [[0.0, 0.9, 2.0]] * 22, "resets": 0}
             for k in range(60)]
    msgs = [{"type": "reference", "t0": 5.0 + i, "data": f.ravel().tolist()} for i, f in enumerate((still, beside, beside))]
    rows = stream_timeline({"dofs": dofs, "messages": msgs, "trace": trace}, model, FPS)
    jumps = [r["ref_takeover_jump"] for r in rows]
    assert np.isnan(jumps[0]) and jumps[1:] == [1.0, 0.0]
