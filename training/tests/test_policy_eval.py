"""`humanx eval-policy` (Tab. 8): rows, the PD/assist property, the policy path against the PD path, IV, errors.

Three test clips cut to 90 frames (the plain PD tracker without assist loses the
body on `point` at frame 69 and holds `talk` and `idle`, which it lost too before
the legs' gains doubled; with assist it holds all three), a tiny
policy exported by a 1-iteration PPO run, and a hand-built ONNX that always
answers zero actions. About 20 CPU seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from humanx.cli import MODELS_DIR, main
from humanx.data.clip import ACTOR, Clip, save_clips
from humanx.data.procedural import generate_clip
from humanx.policy.evaluate import (
    METHODS, OURS, PD, PHC, TEACHER, PolicyBudget, PolicyError, clip_metrics, evaluate_policies,
    markdown_table, policy_spec,
)
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.ppo import PPOConfig, smoke
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import load_spec

XML = MODELS_DIR / "humanoid.xml"
KINDS = ("point", "talk", "idle")  # standing reactions
FRAMES = 90


def _cut(c: Clip, frames: int, shift=(0.0, 0.0, 0.0)) -> Clip:
    pos = c.positions[:frames].copy()
    pos[:, ACTOR] += np.asarray(shift, np.float32)
    return Clip(pos, c.texts, c.kind, c.source, c.heights, c.angles[:frames], c.root_pos[:frames], c.root_rot[:frames],
                c.meta)


@pytest.fixture(scope="module")
def clips() -> list[Clip]:
    # generated here (seeds of the test split's style), so CI needs no data set on disk
    return [_cut(generate_clip(k, 2_000_002 + i), FRAMES) for i, k in enumerate(KINDS)]


@pytest.fixture(scope="module")
def archive(tmp_path_factory, clips) -> Path:
    path = tmp_path_factory.mktemp("clips") / "test.npz"
    save_clips(path, clips)
    return path


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy")
    smoke(XML, iterations=1, num_envs=4, amp=False, eval_steps=2, ppo=PPOConfig(hidden=(16,), steps_per_env=4),
          export_dir=out, log=lambda _: None)
    return out / "policy.onnx"


@pytest.fixture(scope="module")
def zero_policy(tmp_path_factory) -> Path:
    """An ONNX policy whose actions are always 0 (obs @ 0), batch fixed at 1 as rsl-rl exports; no sidecar."""
    spec = load_spec(XML)
    nu = len(spec.actuator_names)
    w = helper.make_tensor("w", TensorProto.FLOAT, [spec.obs_dim, nu], np.zeros(spec.obs_dim * nu, np.float32))
    graph = helper.make_graph([helper.make_node("MatMul", ["obs", "w"], ["actions"])], "zero",
                              [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, spec.obs_dim])],
                              [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [1, nu])], [w])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    model.ir_version = 9
    path = tmp_path_factory.mktemp("zero") / "zero.onnx"
    onnx.save(model, str(path))
    return path


def _quiet(_):
    pass


def test_table_has_the_three_rows_and_missing_policies_are_not_available(archive, tiny_policy, tmp_path):
    missing = tmp_path / "nope" / "policy.onnx"
    res = evaluate_policies(archive, XML, {PD: None, PHC: missing, OURS: tiny_policy}, PolicyBudget(iv_every=10),
                            tmp_path / "out.json", log=_quiet)
    assert [r["method"] for r in res["rows"]] == list(METHODS)
    pd, phc, ours = res["rows"]
    assert phc["metrics"] is None and phc["note"] == f"not available (no {missing})"
    assert pd["assist"] == 1.0 and ours["assist"] == 0.0 and phc["assist"] == 0.0
    for r in (pd, ours):
        m = r["metrics"]
        assert m["clips"] == len(KINDS) and len(r["per_clip"]) == len(KINDS)
        assert all(c["frames"] == FRAMES for c in r["per_clip"])
        assert all(np.isfinite(m["all"][k]) and m["all"][k] >= 0 for k in ("mpjpe_mm", "acc_mm", "vel_mm"))
    table = markdown_table(res["rows"])
    lines = [ln for ln in table.splitlines() if ln.startswith("| ") and not ln.startswith("| Method")]
    assert [ln.split(" | ")[0][2:] for ln in lines] == list(METHODS)
    assert "not available (no" in lines[1]
    saved = json.loads((tmp_path / "out.json").read_text())
    assert saved["meta"]["test_clips"] == len(KINDS) and "disabled" in saved["meta"]["reactor_actor_collisions"]


def test_root_assist_keeps_the_pd_tracker_standing_where_it_falls_without(archive, tmp_path):
    rows = {}
    for assist in (1.0, 0.0):
        res = evaluate_policies(archive, XML, {PD: None}, PolicyBudget(assist=assist, iv_every=30), log=_quiet)
        rows[assist] = res["rows"][0]["metrics"]
    assert rows[1.0]["success_rate"] == 1.0, rows[1.0]
    assert rows[0.0]["success_rate"] < 1.0, rows[0.0]  # the plain PD tracker does not balance every clip
    assert rows[1.0]["all"]["mpjpe_mm"] < rows[0.0]["all"]["mpjpe_mm"]
    # success on every clip: both conventions are the same clips, so the same numbers
    assert rows[1.0]["succ"] == rows[1.0]["all"]
    assert rows[0.0]["succ"]["mpjpe_mm"] < rows[0.0]["all"]["mpjpe_mm"]  # the fall only counts in "all"
    # standing references the floor can give throughout (feasibility.py): success on them is the success rate
    assert rows[0.0]["reference_frames_cop_outside"]["failed"] == 0.0
    assert rows[0.0]["success_on_feasible_clips"] == rows[0.0]["success_rate"]


def test_the_teacher_row_balances_without_assist_where_the_pd_tracker_falls(archive):
    res = evaluate_policies(archive, XML, {PD: None, TEACHER: None}, PolicyBudget(assist=0.0, iv_every=30), log=_quiet)
    pd, teacher = res["rows"]
    assert teacher["method"] == TEACHER and teacher["assist"] == 0.0
    assert pd["metrics"]["success_rate"] < 1.0
    assert teacher["metrics"]["success_rate"] == 1.0, teacher["per_clip"]
    assert teacher["metrics"]["all"]["mpjpe_mm"] < pd["metrics"]["all"]["mpjpe_mm"]


def test_a_zero_action_onnx_policy_gives_exactly_the_pd_rows_metrics(archive, zero_policy):
    res = evaluate_policies(archive, XML, {PD: None, OURS: zero_policy}, PolicyBudget(assist=0.0, iv_every=10),
                            log=_quiet)
    pd, ours = res["rows"]
    assert pd["assist"] == ours["assist"] == 0.0
    assert ours["metrics"] == pd["metrics"]
    assert ours["per_clip"] == pd["per_clip"]


def test_iv_is_zero_with_the_actor_far_away_and_positive_where_they_overlap(clips, tmp_path):
    far = tmp_path / "far.npz"
    save_clips(far, [_cut(c, 40, shift=(10.0, 0.0, 0.0)) for c in clips])
    res = evaluate_policies(far, XML, {PD: None}, PolicyBudget(iv_every=3), log=_quiet)
    m = res["rows"][0]["metrics"]
    assert m["iv_frames"] > 0 and m["IV_litres"] == 0.0 and res["meta"]["reference_IV_litres"] == 0.0
    # the actor standing inside the reactor: IV counts it (collisions are off, so nothing pushes them apart)
    inside = tmp_path / "inside.npz"
    shifted = []
    for c in clips:
        c = _cut(c, 40)
        c.positions[:, ACTOR] = c.positions[:, 1]
        shifted.append(c)
    save_clips(inside, shifted)
    res = evaluate_policies(inside, XML, {PD: None}, PolicyBudget(iv_every=3), log=_quiet)
    assert res["rows"][0]["metrics"]["IV_litres"] > 1.0  # litres: two bodies in one place


@pytest.mark.parametrize("collide", [True, False])
def test_the_env_switch_for_actor_collisions_keeps_or_removes_every_reactor_actor_contact(collide):
    spec = load_spec(XML)
    refs = build_reference_set(mujoco.MjModel.from_xml_path(str(XML)), spec, synthetic_clips(1, 30, seed=0))
    model = TrackingEnv(spec, refs, EnvConfig(num_envs=1, actor_collisions=collide)).model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mocap_bodies = np.flatnonzero(model.body_mocapid >= 0)
    for b in mocap_bodies:  # each actor body onto the reactor body of the same name
        data.mocap_pos[model.body_mocapid[b]] = data.xpos[model.body(model.body(b).name.removeprefix("actor_")).id]
    mujoco.mj_forward(model, data)
    bodies = model.geom_bodyid[data.contact.geom[: data.ncon]] if data.ncon else np.zeros((0, 2), int)
    contacts = int(np.isin(bodies, mocap_bodies).any(1).sum())
    assert (contacts > 0) == collide


def test_malformed_policy_is_an_error_and_the_cli_writes_the_doc_section(archive, tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not an onnx graph")
    with pytest.raises(PolicyError, match="bad.onnx"):
        evaluate_policies(archive, XML, {OURS: bad}, PolicyBudget(), log=_quiet)
    assert main(["eval-policy", "--test", str(archive), "--no-pd", "--no-phc", "--policy", str(bad),
                 "--out", str(tmp_path / "x.json"), "--doc", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.onnx" in err[0]

    doc = tmp_path / "results.md"
    doc.write_text("# r\n\n<!-- policy-eval:start -->\nold\n<!-- policy-eval:end -->\n\ntail\n")
    missing = tmp_path / "missing.onnx"
    assert main(["eval-policy", "--test", str(archive), "--clips", "1", "--iv-every", "30", "--phc", str(missing),
                 "--policy", str(missing), "--out", str(tmp_path / "e.json"), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "old" not in text and text.endswith("<!-- policy-eval:end -->\n\ntail\n")
    assert "humanx eval-policy --test" in text and "--clips 1" in text and "collisions are disabled" in text
    assert text.count("not available (no") == 2 and "| PD + assist | 1 |" in text
    assert json.loads((tmp_path / "e.json").read_text())["meta"]["test_clips"] == 1
    # a comparison run (--doc '') writes no JSON unless asked: the default one backs the docs' table
    monkeypatch.chdir(tmp_path)
    assert main(["eval-policy", "--test", str(archive), "--clips", "1", "--iv-every", "30", "--no-phc", "--no-policy",
                 "--doc", ""]) == 0
    assert not (tmp_path / "docs").exists() and "done in" in capsys.readouterr().out


def test_a_policy_exported_for_other_pd_gains_or_ctrl_ranges_is_refused(archive, tiny_policy, tmp_path):
    sidecar = json.loads(tiny_policy.with_suffix(".json").read_text())
    for field, change in (("kp", lambda v: [k / 2 for k in v]), ("ctrl_range", lambda v: [[lo, hi - 0.1] for lo, hi in v])):
        other = tmp_path / field / "policy.onnx"
        other.parent.mkdir()
        other.write_bytes(tiny_policy.read_bytes())
        bad = json.loads(json.dumps(sidecar))
        bad["action"][field] = change(bad["action"][field])
        other.with_suffix(".json").write_text(json.dumps(bad))
        with pytest.raises(PolicyError, match="PD gains" if field == "kp" else "ctrl ranges"):
            evaluate_policies(archive, XML, {OURS: other}, PolicyBudget(), log=_quiet)


def test_policy_leash_sets_the_sidecar_that_the_evaluation_reads(tiny_policy, tmp_path, capsys):
    policy = tmp_path / "policy.onnx"
    policy.write_bytes(tiny_policy.read_bytes())
    policy.with_suffix(".json").write_text(tiny_policy.with_suffix(".json").read_text())
    assert policy_spec(XML, policy).ref_leash == 0.0  # exported without one: off
    main(["policy-leash", str(policy), "--radius", "0.03", "--return-speed", "0.05"])
    assert "within 0.03 m" in capsys.readouterr().out
    spec = policy_spec(XML, policy)
    assert (spec.ref_leash, spec.ref_leash_return, spec.ref_leash_anchor) == (0.03, 0.05, ("pelvis",))
    main(["policy-leash", str(policy), "--radius", "0.03", "--return-speed", "0.05", "--anchor", "left_ankle", "right_ankle"])
    assert "left_ankle + right_ankle" in capsys.readouterr().out
    assert policy_spec(XML, policy).ref_leash_anchor == ("left_ankle", "right_ankle")
    before = json.loads(tiny_policy.with_suffix(".json").read_text())
    after = json.loads(policy.with_suffix(".json").read_text())
    del after["observation"]["ref_leash"], before["observation"]["ref_leash"]
    assert after == before  # nothing else changed
    for bad in (["--radius", "-0.1"], ["--radius", "0.1", "--return-speed", "-1"]):
        assert main(["policy-leash", str(policy), *bad]) == 2
    assert "need both >= 0" in capsys.readouterr().err
    assert main(["policy-leash", str(policy), "--radius", "0.03", "--anchor", "left_toe"]) == 2
    assert "anchor ['left_toe']" in capsys.readouterr().err
    assert policy_spec(XML, policy).ref_leash == 0.03  # a refused change leaves the sidecar as it was
    assert main(["policy-leash", str(tmp_path / "none.onnx"), "--radius", "0.03"]) == 2
    assert "not a policy sidecar" in capsys.readouterr().err


def test_policy_reach_sets_the_sidecar_that_the_evaluation_reads(tiny_policy, tmp_path, capsys):
    policy = tmp_path / "policy.onnx"
    policy.write_bytes(tiny_policy.read_bytes())
    policy.with_suffix(".json").write_text(tiny_policy.with_suffix(".json").read_text())
    assert policy_spec(XML, policy).actor_reach == 0.0  # exported without one: off
    main(["policy-reach", str(policy), "--radius", "3"])
    assert "farther than 3 m" in capsys.readouterr().out
    assert policy_spec(XML, policy).actor_reach == 3.0
    before = json.loads(tiny_policy.with_suffix(".json").read_text())
    after = json.loads(policy.with_suffix(".json").read_text())
    assert after["observation"]["actor_reach"]["set_by"] == "humanx policy-reach --radius 3"
    del after["observation"]["actor_reach"], before["observation"]["actor_reach"]
    assert after == before  # nothing else changed
    assert main(["policy-reach", str(policy), "--radius", "-1"]) == 2
    assert "need >= 0" in capsys.readouterr().err
    assert policy_spec(XML, policy).actor_reach == 3.0  # a refused change leaves the sidecar as it was


def test_at_a_failure_the_pelvis_off_its_feet_tells_tipping_from_walking_off():
    spec = load_spec(XML)
    head, ankles = spec.joint_names.index("head"), [spec.joint_names.index(f"{s}_ankle") for s in ("left", "right")]
    rng = np.random.default_rng(0)
    ref = np.repeat(rng.normal(0.0, 0.3, (1, 22, 3)), 20, axis=0) + np.array([0.0, 0.0, 1.0])
    walked_off = ref + np.linspace(0.0, 0.8, 20)[:, None, None] * np.array([1.0, 0.0, 0.0])  # upright, 0.8 m away
    tipped = ref.copy()
    tipped[:, [j for j in range(22) if j not in ankles]] += np.linspace(0.0, 0.8, 20)[:, None, None] * np.array([0.0, 1.0, 0.0])
    off = clip_metrics(walked_off, ref, head, ankles, 0.0, False)
    tip = clip_metrics(tipped, ref, head, ankles, 0.0, False)
    assert off["failure"] == tip["failure"] == "mean joint error > 0.5 m"
    assert off["pelvis_off_feet_at_failure_m"] == pytest.approx(0.0, abs=1e-9)
    assert tip["pelvis_off_feet_at_failure_m"] == pytest.approx(np.linspace(0.0, 0.8, 20)[tip["failed_at_frame"]])
    assert clip_metrics(ref, ref, head, ankles, 0.0, False)["pelvis_off_feet_at_failure_m"] is None
