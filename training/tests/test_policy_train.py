"""`humanx train-policy`: the curriculum rules, and a tiny run that resumes where it stopped.

The run uses synthetic clips written to a temporary archive (no procedural data
set needed) and tiny sizes: 4 envs x 8 steps, a 32-32 MLP; it must still write
the whole run folder, continue the iteration count on --resume and end with
the assist at 0.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
import json

import mujoco
import numpy as np
import onnxruntime as ort
import pytest
import torch
from tensordict import TensorDict

from humanx.cli import main
from humanx.data.clip import DataError, save_clips
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.export import export_ensemble
from humanx.policy.ppo import Trainer
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import load_spec
from humanx.policy.train import (CONFIGS, Curriculum, PolicyTrainConfig, Schedule, init_networks, load_reference_clips,
                                  load_reference_set)


def test_assist_drops_on_success_and_meets_the_deadline():
    c = Curriculum(assist_start=1.0, assist_step=0.25, success_threshold=0.9, success_window=2, patience=2,
                   deadline_from=0.3, assist_zero_by=0.5, noise_final=0.02, mismatch_final=0.2)
    s = Schedule(c, iterations=100)  # deadline: 1 until iteration 30, 0 from 50 on
    for it in range(10):  # failing: no drop
        s.update(it, terminated=5, completed=5)
    assert s.level == 1.0 and s.success_rate() == 0.5
    for it in range(10, 14):  # succeeding: one drop per `patience` iterations
        s.update(it, terminated=0, completed=10)
    assert s.level == 0.5
    env = EnvConfig()
    s.apply(env)
    assert (env.assist, env.actor_noise, env.mismatch_prob) == (0.5, 0.01, 0.1)  # ramped with the progress
    for it in range(14, 49):
        s.update(it, terminated=10, completed=0)  # failing again: the deadline alone lowers it
    assert 0 < s.level <= (50 - 49) / 20 + 1e-12
    s.update(49, terminated=10, completed=0)
    s.apply(env)
    assert (env.assist, env.actor_noise, env.mismatch_prob) == (0.0, 0.02, 0.2)


def test_tiny_run_writes_the_run_folder_and_resumes(tmp_path):
    clips = tmp_path / "clips.npz"
    save_clips(clips, synthetic_clips(2, 60, seed=3))
    cfg = json.loads((CONFIGS / "cpu.json").read_text())
    cfg.update(num_envs=4, iterations=2, checkpoint_every=1, max_clips=0, extra_data=[], distill={}, critic_warmup=0)
    cfg["ppo"].update(steps_per_env=8, hidden=[32, 32], amp_epochs=1)
    cfg["curriculum"].update(patience=1, success_window=1, assist_start=0.2)  # PPO from the PD tracker, with help
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(cfg))
    run = tmp_path / "run"
    args = ["train-policy", "--config", str(path), "--data", str(clips), "--out", str(run), "--no-progress", "--seed", "7"]

    assert main(args) == 0
    assert json.loads((run / "config.json").read_text())["seed"] == 7 != cfg["seed"]  # --seed overrides the config's
    rows = list(csv.DictReader(open(run / "log.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    assert float(rows[0]["assist"]) == cfg["curriculum"]["assist_start"] > 0 and float(rows[0]["actor_noise"]) == 0.0
    assert torch.load(run / "checkpoint.pt", weights_only=False)["iter"] == 2
    for f in ("config.json", "curves.png", "policy.onnx", "policy.json"):
        assert (run / f).stat().st_size > 0, f

    assert main(args + ["--resume", "--iterations", "3"]) == 0
    rows = list(csv.DictReader(open(run / "log.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert [int(r["samples"]) for r in rows] == [32, 64, 96]
    assert float(rows[-1]["assist"]) == 0.0  # the curriculum ends without help
    assert float(rows[-1]["mismatch_prob"]) == cfg["curriculum"]["mismatch_final"]
    assert torch.load(run / "checkpoint.pt", weights_only=False)["iter"] == 3
    training = json.loads((run / "policy.json").read_text())["training"]
    assert training["iterations"] == 3 and training["final_assist"] == 0.0


def test_extra_references_join_at_their_iteration(tmp_path):
    clips, extra = tmp_path / "clips.npz", tmp_path / "extra.npz"
    save_clips(clips, synthetic_clips(2, 60, seed=3))
    save_clips(extra, synthetic_clips(3, 60, seed=4, motion=0.0))
    cfg = json.loads((CONFIGS / "cpu.json").read_text())
    cfg.update(num_envs=4, iterations=3, checkpoint_every=1, max_clips=0, standing_clips=0, distill={},
               data=str(clips), extra_data=[str(extra)], extra_data_from=2, out=str(tmp_path / "run"))
    cfg["ppo"].update(steps_per_env=8, hidden=[32, 32], amp_epochs=1)
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(cfg))
    seen = []
    import humanx.policy.env as env_module

    real = env_module.TrackingEnv.set_references

    def spy(self, refs):
        seen.append(refs.clips)
        real(self, refs)

    env_module.TrackingEnv.set_references = spy
    try:
        assert main(["train-policy", "--config", str(path), "--no-progress"]) == 0
    finally:
        env_module.TrackingEnv.set_references = real
    assert seen == [5]  # once, at iteration 2: the 2 clips + the 3 extra ones
    rows = list(csv.DictReader(open(tmp_path / "run" / "log.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]


def test_distilled_run_starts_ppo_from_the_student_and_warms_the_critic_first(tmp_path):
    clips = tmp_path / "clips.npz"
    save_clips(clips, synthetic_clips(2, 60, seed=3, motion=0.3))
    cfg = json.loads((CONFIGS / "cpu.json").read_text())
    assert cfg["distill"], "the shipped recipe distills the teacher first"
    cfg.update(num_envs=4, iterations=3, checkpoint_every=1, max_clips=0, standing_clips=1, standing_frames=60,
               hold_end=10, data=str(clips), extra_data=[], critic_warmup=2, out=str(tmp_path / "run"))
    cfg["distill"] = {"rounds": 2, "steps_per_round": 8, "beta_rounds": 1, "batch": 32}
    cfg["ppo"].update(steps_per_env=8, hidden=[32, 32], amp_epochs=1)
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(cfg))
    weights = []
    import humanx.policy.ppo as ppo_module

    real = ppo_module.Trainer.iterate

    def spy(self):
        weights.append([p.detach().clone() for p in self.runner.alg.actor.parameters()])
        row = real(self)
        after[:] = [p.detach().clone() for p in self.runner.alg.actor.parameters()]
        return row

    after: list = []

    ppo_module.Trainer.iterate = spy
    try:
        assert main(["train-policy", "--config", str(path), "--no-progress"]) == 0
    finally:
        ppo_module.Trainer.iterate = real
    run = tmp_path / "run"
    assert len(list(csv.DictReader(open(run / "distill.csv")))) == 2
    assert (run / "distilled" / "policy.onnx").stat().st_size > 0
    assert json.loads((run / "policy.json").read_text())["training"]["distill"]["round"] == "1"
    final = after
    same = lambda a, b: all(torch.equal(x, y) for x, y in zip(a, b))  # noqa: E731
    assert same(weights[0], weights[1]) and same(weights[1], weights[2]), "the actor moved during the critic warm-up"
    assert not same(weights[2], final), "PPO never trained the actor after the warm-up"
    assert not same(weights[0], [torch.zeros_like(w) for w in weights[0]])


def test_hold_last_pose_appends_still_frames():
    from humanx.policy.train import hold_last_pose

    clip = synthetic_clips(1, 30, seed=5, motion=1.0)[0]
    held = hold_last_pose(clip, 12)
    assert held.frames == 42 and held.kind == clip.kind
    for k in ("positions", "angles", "root_pos", "root_rot"):
        a, b = getattr(clip, k), getattr(held, k)
        assert (b[:30] == a).all() and (b[30:] == a[-1]).all(), k
    assert not (clip.positions[0] == clip.positions[-1]).all()  # the clip moves: the check above can fail


def tiny_distillation_config(tmp_path, out: str) -> dict:
    """cpu.json cut to one DAgger round of 4 envs x 4 steps on two synthetic clips, no PPO, into tmp_path/out."""
    clips = tmp_path / "clips.npz"
    save_clips(clips, synthetic_clips(2, 60, seed=3, motion=0.3))
    cfg = json.loads((CONFIGS / "cpu.json").read_text())
    cfg.update(num_envs=4, iterations=0, max_clips=0, standing_clips=0, hold_end=0, data=str(clips), extra_data=[],
               out=str(tmp_path / out))
    cfg["distill"] = {"rounds": 1, "steps_per_round": 4, "beta_rounds": 1, "batch": 16}
    cfg["ppo"].update(hidden=[16, 16])
    return cfg


def test_a_distillation_only_run_exports_a_sidecar_the_page_can_parse(tmp_path):
    # iterations 0 (the shipped student): no PPO row to report, which once came out as NaN, not JSON
    cfg = tiny_distillation_config(tmp_path, "run")
    path = tmp_path / "distill.json"
    path.write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(path), "--no-progress"]) == 0

    def no_constants(name):
        raise ValueError(f"{name} in policy.json")

    training = json.loads((tmp_path / "run" / "policy.json").read_text(), parse_constant=no_constants)["training"]
    assert training["iterations"] == 0 and training["final_success_rate"] is None


def test_a_refitted_run_keeps_its_rounds_student_and_the_two_average_into_one_policy(tmp_path, capsys):
    cfg = tiny_distillation_config(tmp_path, "run")
    cfg["distill"].update(rounds=2, refit_epochs=3, refit_holdout=0.25)
    (tmp_path / "run.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "run.json"), "--no-progress"]) == 0
    run = tmp_path / "run"
    refit_rows = list(csv.DictReader(open(run / "refit.csv")))
    assert [int(r["epoch"]) for r in refit_rows] == [0, 1, 2] and float(refit_rows[-1]["holdout_loss"]) > 0
    members = [run / "rounds" / "policy.onnx", run / "policy.onnx"]
    assert main(["ensemble-policy", *map(str, members), "--out", str(tmp_path / "both")]) == 0

    obs = np.random.default_rng(1).standard_normal((8, json.loads((run / "policy.json").read_text())["observation"]["size"]))
    act = lambda p: np.concatenate([ort.InferenceSession(str(p)).run(None, {"obs": o[None].astype(np.float32)})[0] for o in obs])  # noqa: E731
    a, b = act(members[0]), act(members[1])
    assert np.abs(a - b).max() > 1e-3  # the refit is another network than the rounds' student
    np.testing.assert_allclose(act(tmp_path / "both" / "policy.onnx"), (a + b) / 2, atol=1e-5)
    side = json.loads((tmp_path / "both" / "policy.json").read_text())
    assert side["observation"] == json.loads((run / "policy.json").read_text())["observation"]
    assert side["training"]["members"] == [str(m) for m in members] and side["training"]["iterations"] == 0
    # a member of an ensemble on its own (policy.onnx#k): the pair's second member beside the first policy again
    both = tmp_path / "both" / "policy.onnx"
    assert main(["ensemble-policy", f"{both}#1", str(members[0]), "--out", str(tmp_path / "again")]) == 0
    np.testing.assert_allclose(act(tmp_path / "again" / "policy.onnx"), (b + a) / 2, atol=1e-5)
    again = json.loads((tmp_path / "again" / "policy.json").read_text())["training"]  # member 1's own name and record
    assert again["members"] == [str(members[1]), str(members[0])]
    assert again["member_training"][0] == side["training"]["member_training"][1]
    # and the members of that one, which holds another ensemble's member (as the shipped trio does)
    assert main(["ensemble-policy", f"{tmp_path / 'again' / 'policy.onnx'}#0", f"{tmp_path / 'again' / 'policy.onnx'}#1",
                 str(members[1]), "--out", str(tmp_path / "trio")]) == 0
    np.testing.assert_allclose(act(tmp_path / "trio" / "policy.onnx"), (2 * b + a) / 3, atol=1e-5)
    assert main(["ensemble-policy", f"{both}#2", str(members[0]), "--out", str(tmp_path / "no")]) != 0
    assert "no member 2" in capsys.readouterr().err and not (tmp_path / "no").exists()

    # members that do not observe the same things are refused, in one line, and nothing is written
    other = json.loads((run / "policy.json").read_text())
    other["observation"]["ref_offsets"] = [1, 2, 4]
    (tmp_path / "odd").mkdir()
    (tmp_path / "odd" / "policy.onnx").write_bytes(members[1].read_bytes())
    (tmp_path / "odd" / "policy.json").write_text(json.dumps(other))
    capsys.readouterr()
    assert main(["ensemble-policy", str(members[0]), str(tmp_path / "odd" / "policy.onnx"), "--out", str(tmp_path / "no")]) != 0
    assert "differs" in capsys.readouterr().err and not (tmp_path / "no").exists()
    (tmp_path / "odd" / "policy.onnx").write_bytes(b"not a model")
    (tmp_path / "odd" / "policy.json").write_text((run / "policy.json").read_text())
    assert main(["ensemble-policy", str(members[0]), str(tmp_path / "odd" / "policy.onnx"), "--out", str(tmp_path / "no")]) != 0
    assert "not a policy.onnx" in capsys.readouterr().err and not (tmp_path / "no").exists()


def test_a_run_can_start_from_another_runs_networks_and_label_with_the_look_ahead_teacher(tmp_path, capsys):
    cfg = tiny_distillation_config(tmp_path, "first")
    (tmp_path / "first.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "first.json"), "--no-progress"]) == 0
    # the second run distills at learning rate 0: its networks stay the first run's if (and only if) it started there
    cfg.update(out=str(tmp_path / "second"), init=str(tmp_path / "first" / "checkpoint.pt"))
    cfg["distill"].update(learning_rate=0.0, lookahead={"horizon": 2, "candidates": [[0, 0], [1, 0]]})
    (tmp_path / "second.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "second.json"), "--no-progress"]) == 0
    first, second = (torch.load(tmp_path / r / "checkpoint.pt", weights_only=False)["actor_state_dict"]
                     for r in ("first", "second"))
    moving = [k for k in first if "normalizer" not in k]  # the normaliser takes in the new round's observations
    assert moving and all(torch.equal(first[k], second[k]) for k in moving)

    cfg.update(out=str(tmp_path / "third"))  # the config names the first run; --init overrides it
    (tmp_path / "third.json").write_text(json.dumps(cfg))
    capsys.readouterr()
    assert main(["train-policy", "--config", str(tmp_path / "third.json"), "--init", str(tmp_path / "nope.pt"), "--no-progress"]) != 0
    assert "nope.pt: no checkpoint to start from" in capsys.readouterr().err


def test_a_run_that_observes_the_reference_further_ahead_starts_acting_as_its_init(tmp_path):
    cfg = tiny_distillation_config(tmp_path, "first")
    (tmp_path / "first.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "first.json"), "--no-progress"]) == 0
    narrow, wide = PolicyTrainConfig(**cfg), PolicyTrainConfig(**{**cfg, "ref_offsets": [1, 2, 3, 9]})
    specs = narrow.policy_spec(), wide.policy_spec()
    refs = build_reference_set(mujoco.MjModel.from_xml_path(specs[0].xml_path), specs[0],
                               synthetic_clips(2, 60, seed=1, motion=1.0))
    acts, obs = [], []
    for spec in specs:  # the same states (same seed), observed with and without t+9
        env = TrackingEnv(spec, refs, EnvConfig(num_envs=2, seed=3))
        trainer = Trainer(env, narrow.ppo_config())
        init_networks(trainer, tmp_path / "first" / "checkpoint.pt", spec)
        obs.append(env.observe())
        with torch.no_grad():
            acts.append(trainer.runner.get_inference_policy()(TensorDict({"policy": torch.from_numpy(obs[-1])}, batch_size=[2])))
    assert obs[1].shape[1] == obs[0].shape[1] + 66  # one more frame of 22 joints
    ref = obs[1][:, specs[1].slices["ref_pos"]].reshape(2, 4, 22, 3)
    assert np.abs(ref[:, 3] - ref[:, 2]).max() > 0.01  # t+9 is not t+3 again
    assert torch.allclose(acts[0], acts[1], atol=1e-6)

    with pytest.raises(DataError, match="networks do not fit"):  # a checkpoint with other hidden sizes
        other = Trainer(TrackingEnv(specs[0], refs, EnvConfig(num_envs=2)), PolicyTrainConfig(**{**cfg, "ppo": {**cfg["ppo"], "hidden": [8]}}).ppo_config())
        init_networks(other, tmp_path / "first" / "checkpoint.pt", specs[0])


def test_kind_copies_repeat_the_clips_of_a_kind_among_the_references(tmp_path):
    clips = synthetic_clips(3, 30, seed=5, motion=0.3)
    clips[1] = dataclasses.replace(clips[1], kind="handshake")
    save_clips(tmp_path / "clips.npz", clips)
    base = {"data": str(tmp_path / "clips.npz"), "standing_clips": 0}
    plain = load_reference_clips(PolicyTrainConfig(**base))
    mined = load_reference_clips(PolicyTrainConfig(**base, kind_copies={"handshake": 3, "hug": 4}))
    assert [c.kind for c in plain].count("handshake") == 1
    assert [c.kind for c in mined].count("handshake") == 3  # three in all; a kind with no clips adds none
    assert len(mined) == len(plain) + 2


def test_make_way_clips_are_tracked_as_recorded_and_observed_as_planned(tmp_path):
    """The make-way clips' reactor is what the env tracks; what it observes is the shipped planner's reaction to the
    same actor; the other clips observe what they track."""
    from humanx import axes
    from humanx.data.clip import REACTOR
    from humanx.planner.react import Planner, react

    save_clips(tmp_path / "clips.npz", synthetic_clips(2, 40, seed=5, motion=0.3))
    way = synthetic_clips(2, 60, seed=6, motion=1.0)
    save_clips(tmp_path / "way.npz", way)
    cfg = PolicyTrainConfig(data=str(tmp_path / "clips.npz"), make_way_data=str(tmp_path / "way.npz"), make_way_copies=2)
    spec = cfg.policy_spec()
    refs = load_reference_set(cfg, spec)
    assert refs.clips == 2 + 2 * 2
    assert refs.observes_other(np.arange(refs.clips)).tolist() == [False, False, True, True, True, True]
    alone = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, way)
    for c in (2, 3):  # tracked: the recorded reactor, as in a set without plans
        rows = slice(refs.starts[c], refs.starts[c] + refs.lengths[c])
        assert np.array_equal(refs.pos[rows], alone.pos[rows.start - 40 * 2 : rows.stop - 40 * 2])
    plan = axes.to_mujoco(react(Planner(CONFIGS.parents[3] / "public/models/planner.onnx", seed=cfg.seed), way[0]))
    rows = slice(refs.starts[2], refs.starts[2] + refs.lengths[2])
    assert np.abs(refs.observed[rows] - plan).max() < 0.02  # the plan, through the hinge angles on the sim body
    assert np.linalg.norm(refs.observed[rows] - refs.pos[rows], axis=-1).mean() > 0.02  # which is not the recording
    ordinary = slice(0, refs.starts[2])
    assert np.array_equal(refs.observed[ordinary], refs.pos[ordinary])


def test_actions_are_residuals_on_the_observed_reference_and_a_teachers_on_what_it_tracks(model):
    """Where the set observes another reactor than it tracks, the PD targets are the observed one's (the page's are
    its plan's), and a teacher's actions carry it to the tracked one's: it drives the body as on a set without."""
    from humanx.policy.teacher import BalanceTeacher

    spec = load_spec(CONFIGS.parents[3] / "public/models/humanoid.xml")
    tracked, seen = synthetic_clips(1, 30, seed=5, motion=1.0)[0], synthetic_clips(1, 30, seed=6, motion=1.0)[0]
    both = build_reference_set(model, spec, [tracked], observed=[seen])
    alone = build_reference_set(model, spec, [tracked])
    cfg = EnvConfig(num_envs=1, actor_noise=0.0, mismatch_prob=0.0, auto_reset=False)
    envs = [TrackingEnv(spec, refs, cfg) for refs in (both, alone)]
    for env in envs:
        env.start_at(np.array([0]))
    offset = envs[0].tracked_base_offset()
    assert np.abs(offset).max() > 0.1 and np.abs(envs[1].tracked_base_offset()).max() == 0.0
    acts = [BalanceTeacher(e).actions() for e in envs]
    assert np.allclose(acts[0] - acts[1], offset, atol=1e-4)
    for e, a in zip(envs, acts):
        e.step(a)
    assert np.allclose(envs[0].datas[0].ctrl, envs[1].datas[0].ctrl, atol=1e-5)
    assert np.allclose(envs[0].datas[0].qpos, envs[1].datas[0].qpos, atol=1e-4)
    for e in envs:  # a zero action: each set's own reactor's PD targets
        e.start_at(np.array([0]))
        e.step(np.zeros((1, model.nu)))
    assert np.abs(envs[0].datas[0].ctrl - envs[1].datas[0].ctrl).max() > 0.05


def test_make_way_episodes_begin_at_or_before_the_cue(tmp_path, model):
    """A make-way clip's episodes begin no later than its cue (the actor sets off); other clips' anywhere."""
    save_clips(tmp_path / "clips.npz", synthetic_clips(1, 60, seed=5))
    way = [dataclasses.replace(c, meta={**c.meta, "cue_frame": 6}) for c in synthetic_clips(1, 60, seed=6)]
    save_clips(tmp_path / "way.npz", way)
    cfg = PolicyTrainConfig(data=str(tmp_path / "clips.npz"), make_way_data=str(tmp_path / "way.npz"),
                            standing_clips=0, hold_end=0)
    spec = cfg.policy_spec()
    refs = load_reference_set(cfg, spec)
    assert refs.begin_within.tolist() == [59, 7]
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=64, mismatch_prob=0.0))
    began = {0: [], 1: []}
    for _ in range(4):
        env.reset(np.arange(64))
        for c in (0, 1):
            began[c] += (env.frame[env.clip == c] - refs.starts[c]).tolist()
    assert 0 <= min(began[1]) and max(began[1]) <= 6
    assert max(began[0]) > 20  # the ordinary clip's anywhere
    with pytest.raises(ValueError, match="begin_within"):
        build_reference_set(model, spec, way, begin_within=[0])


def test_make_way_clips_can_be_kept_to_one_way_out(tmp_path):
    from humanx.policy.train import make_way_clips

    way = [dataclasses.replace(c, meta={**c.meta, "variant": v})
           for c, v in zip(synthetic_clips(3, 40, seed=6), ("aside", "back", "aside"))]
    save_clips(tmp_path / "way.npz", way)
    cfg = PolicyTrainConfig(make_way_data=str(tmp_path / "way.npz"), make_way_variants=["back"], hold_end=0)
    kept, plans = make_way_clips(cfg)
    assert len(kept) == len(plans) == 1 and np.array_equal(kept[0].positions, way[1].positions)
    with pytest.raises(DataError, match="no make-way clips"):
        make_way_clips(dataclasses.replace(cfg, make_way_variants=["sideways"]))


def test_the_policy_is_leashed_to_what_it_observes_and_the_teacher_to_what_it_tracks(model):
    """An observed reactor 0.5 m beside the tracked one: obs_shift brings the observed within the leash of the body
    (which starts on the tracked), ref_shift stays 0; such clips are never given another clip's actor or a walk-in."""
    spec = dataclasses.replace(load_spec(CONFIGS.parents[3] / "public/models/humanoid.xml"), ref_leash=0.03)
    clip = synthetic_clips(1, 30, seed=5)[0]
    beside = dataclasses.replace(clip, root_pos=clip.root_pos + np.array([0.5, 0.0, 0.0], np.float32))
    refs = build_reference_set(model, spec, [clip, clip], observed=[None, beside])
    cfg = EnvConfig(num_envs=2, mismatch_prob=1.0, walk_in_prob=1.0, actor_noise=0.0)
    env = TrackingEnv(spec, refs, cfg)
    assert (env.mismatch[env.clip == 1] < 0).all() and (env.walk_in[env.clip == 1, 0] < 0).all()
    assert (env.mismatch[env.clip == 0] >= 0).all()
    env.start_at(np.array([0, 1]))
    assert np.abs(env.ref_shift).max() < 1e-9
    assert np.linalg.norm(env.obs_shift[1]) == pytest.approx(0.5 - 0.03, abs=1e-3)
    assert np.abs(env.obs_shift[0]).max() < 1e-9  # a clip observed as tracked: the shifts agree
    # the observation: the plan beside, leashed, within the leash of the one tracked; unleashed, 0.5 m off
    assert np.abs(np.diff(env.observe(), axis=0)).max() <= 0.03 + 1e-4
    unleashed = TrackingEnv(dataclasses.replace(spec, ref_leash=0.0), refs, cfg)
    unleashed.start_at(np.array([0, 1]))
    assert np.abs(np.diff(unleashed.observe(), axis=0)).max() > 0.4  # (in the heading frame: not all along one axis)


def test_a_run_starts_from_an_exported_policy_or_one_member_of_an_ensemble(tmp_path):
    """On a machine without the runs behind the shipped files: the actor read back from policy.onnx (or from one
    member of an ensemble) acts as the checkpoint it was exported from."""
    cfg = tiny_distillation_config(tmp_path, "first")
    (tmp_path / "first.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "first.json"), "--no-progress"]) == 0
    run = tmp_path / "first"
    export_ensemble([run / "policy.onnx", run / "policy.onnx"], tmp_path / "pair")
    conf = PolicyTrainConfig(**cfg)
    spec = conf.policy_spec()
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, synthetic_clips(2, 60, seed=1, motion=1.0))

    def act(init: Path | None) -> torch.Tensor:  # the same states (same seed) every time
        env = TrackingEnv(spec, refs, EnvConfig(num_envs=2, seed=3))
        trainer = Trainer(env, conf.ppo_config())
        if init is not None:
            init_networks(trainer, init, spec)
        with torch.no_grad():
            return trainer.runner.get_inference_policy()(TensorDict({"policy": torch.from_numpy(env.observe())}, batch_size=[2]))

    expect = act(run / "checkpoint.pt")
    assert not torch.allclose(expect, act(None), atol=1e-4)  # the init matters
    assert torch.allclose(act(run / "policy.onnx"), expect, atol=1e-5)
    assert torch.allclose(act(tmp_path / "pair" / "policy.onnx#1"), expect, atol=1e-5)
    with pytest.raises(DataError, match="an ensemble; name one of its members"):
        act(tmp_path / "pair" / "policy.onnx")
    with pytest.raises(DataError, match="no policy member 2"):
        act(tmp_path / "pair" / "policy.onnx#2")
    with pytest.raises(DataError, match="by its number"):
        act(tmp_path / "pair" / "policy.onnx#last")
    wide = PolicyTrainConfig(**{**cfg, "ref_offsets": [1, 2, 3, 9]}).policy_spec()
    with pytest.raises(DataError, match="observes"):
        init_networks(Trainer(TrackingEnv(wide, refs, EnvConfig(num_envs=2)), conf.ppo_config()), run / "policy.onnx", wide)


def test_a_leash_set_in_training_averages_with_the_same_leash_set_after_export(tmp_path):
    import shutil

    cfg = {**tiny_distillation_config(tmp_path, "leashed"), "ref_leash": 0.03, "ref_leash_return": 0.05}
    (tmp_path / "leashed.json").write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(tmp_path / "leashed.json"), "--no-progress"]) == 0
    run, later = tmp_path / "leashed", tmp_path / "later"
    shutil.copytree(run, later)
    leash = ["policy-leash", str(later / "policy.json"), "--return-speed", "0.05", "--anchor", "pelvis"]
    assert main(leash + ["--radius", "0.03"]) == 0  # the same rule, now with a set_by
    assert "set_by" in json.loads((later / "policy.json").read_text())["observation"]["ref_leash"]
    export_ensemble([run / "policy.onnx", later / "policy.onnx"], tmp_path / "pair")
    assert main(leash + ["--radius", "0.05"]) == 0  # another rule: not averaged
    with pytest.raises(DataError, match="differs"):
        export_ensemble([run / "policy.onnx", later / "policy.onnx"], tmp_path / "pair2")


def test_make_way_clips_are_cut_around_their_cue():
    from humanx.policy.train import around_cue

    clip = dataclasses.replace(synthetic_clips(1, 300, seed=5)[0], meta={"cue_frame": 100})
    cut = around_cue(clip, 1.0, 2.0)
    assert cut.frames == 30 + 60 + 1 and cut.meta["cue_frame"] == 30
    assert np.array_equal(cut.positions, clip.positions[70:161])
    assert around_cue(clip, 5.0, 20.0).frames == 300  # no further than the clip
    with pytest.raises(DataError, match="cue_frame"):
        around_cue(synthetic_clips(1, 30, seed=5)[0], 1.0, 1.0)


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.json")), ids=lambda p: p.name)
def test_every_shipped_config_loads_and_builds_its_env_config(path):
    cfg = PolicyTrainConfig.load(path)  # an unknown key (a typo) is refused here or by EnvConfig below
    assert cfg.env_config().num_envs == cfg.num_envs
