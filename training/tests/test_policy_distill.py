"""DAgger's labelling in worker processes, and a distillation that continues after an interruption."""

from __future__ import annotations

import csv
import json

import mujoco
import numpy as np
import pytest
import torch

from humanx.cli import MODELS_DIR, main
from humanx.data.clip import DataError
from humanx.policy import distill as distill_module
from humanx.policy.distill import DistillConfig, Labeller, _Pool, chronological
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.ppo import PPOConfig, Trainer
from humanx.policy.reference import build_reference_set, synthetic_clips
from humanx.policy.spec import load_spec
from humanx.policy.train import CONFIGS, PolicyTrainConfig

from test_policy_train import tiny_distillation_config


@pytest.fixture(scope="module")
def setup():
    spec = load_spec(MODELS_DIR / "humanoid.xml")
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, synthetic_clips(3, 120, seed=2, motion=0.5))
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=4, assist=0.0, mismatch_prob=0.0, seed=5))
    torch.manual_seed(0)
    return env, Trainer(env, PPOConfig(hidden=(32, 32), amp=False))


def test_workers_return_what_the_labeller_gives_in_process_with_the_students_current_weights(setup):
    env, trainer = setup
    cfg = DistillConfig(steps_per_round=6, workers=2)
    actor = trainer.runner.alg.actor
    labeller = Labeller(env, cfg)
    pool = _Pool(env, cfg, actor, labeller.tau_ref)
    try:
        with torch.no_grad():  # after the fork: the workers only act like this if the weights reach them
            for p in actor.parameters():
                p.add_(0.05 * torch.randn_like(p))
        obs, act, ended, fell = pool.run(actor, 0.5, [7, 3])
    finally:
        pool.close()
    assert obs.shape == (4 * 6, env.spec.obs_dim) and act.shape == (4 * 6, env.model.nu)
    # the same two envs (the workers' seeds) with the same rng, in this process
    want = []
    for i in range(2):
        sub = TrackingEnv(env.spec, env.refs, EnvConfig(num_envs=2, assist=0.0, mismatch_prob=0.0, seed=5 * 1000 + i + 1),
                          model=env.model)
        want.append(Labeller(sub, cfg, labeller.tau_ref).run(actor, 0.5, np.random.default_rng([7, 3, i])))
    # rows: worker 0's 6 steps x 2 envs, then worker 1's
    np.testing.assert_array_equal(obs, np.concatenate([w[0] for w in want]))
    np.testing.assert_array_equal(act, np.concatenate([w[1] for w in want]))
    assert not np.array_equal(want[0][0], want[1][0])  # the workers' envs differ


def test_a_worker_that_dies_is_named_in_one_error(setup):
    env, trainer = setup
    cfg = DistillConfig(steps_per_round=2, workers=2)
    actor = trainer.runner.alg.actor
    pool = _Pool(env, cfg, actor, Labeller(env, cfg).tau_ref)
    try:
        pool.procs[1].kill()
        pool.procs[1].join()
        with pytest.raises(DataError, match="distillation worker 1 died"):
            pool.run(actor, 1.0, [0, 0])
    finally:
        pool.close()
    with pytest.raises(DataError, match="does not divide num_envs 4"):
        _Pool(env, DistillConfig(workers=3), actor, None)


@pytest.mark.parametrize("more_rounds", [0, 1])  # 1: resumed with a bigger buffer, which keeps the saved labels
def test_an_interrupted_distillation_resumes_after_its_last_round(tmp_path, monkeypatch, more_rounds):
    cfg = tiny_distillation_config(tmp_path, "run")
    cfg["distill"].update(rounds=3, workers=2, save_every_s=0)
    path = tmp_path / "run.json"
    path.write_text(json.dumps(cfg))
    real, calls, stop = distill_module._Pool.run, [], [True]

    def interrupted(self, *a):
        calls.append(a[-1])
        if len(calls) == 3 and stop:
            raise KeyboardInterrupt  # the session is cut off in the third round
        return real(self, *a)

    monkeypatch.setattr(distill_module._Pool, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(["train-policy", "--config", str(path), "--no-progress"])
    run = tmp_path / "run"
    saved = torch.load(run / "distill-state.pt", weights_only=False)
    assert [r["round"] for r in saved["log"]] == [0, 1] and not (run / "checkpoint.pt").exists()

    calls.clear(), stop.clear()
    cfg["distill"]["rounds"] += more_rounds
    path.write_text(json.dumps(cfg))
    assert main(["train-policy", "--config", str(path), "--no-progress", "--resume"]) == 0
    assert [c[1] for c in calls] == list(range(2, 3 + more_rounds))  # the seeds name the round: the third ran again
    rows = list(csv.DictReader(open(run / "distill.csv")))
    assert [int(r["round"]) for r in rows] == list(range(3 + more_rounds))
    assert float(rows[1]["loss"]) == pytest.approx(saved["log"][1]["loss"])
    # the saved rounds' states came back (alone: 16), 4 steps x 4 envs a round
    assert [int(r["buffer"]) for r in rows[2:]] == [16 * k for k in range(3, 3 + more_rounds + 1)]
    assert (run / "checkpoint.pt").exists() and not (run / "distill-state.pt").exists()


def test_a_saved_ring_buffer_comes_back_oldest_first_with_its_newest_rows():
    ring = np.array([6, 7, 8, 3, 4, 5])  # written 3..8, wrapped: the head (next slot) is 3
    assert chronological(ring, 3, 10).tolist() == [3, 4, 5, 6, 7, 8]  # a bigger buffer keeps all
    assert chronological(ring, 3, 4).tolist() == [5, 6, 7, 8]  # a smaller one the newest
    assert chronological(np.array([0, 1, 2]), 3, 10).tolist() == [0, 1, 2]  # never wrapped: head == filled


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.json")))
def test_every_shipped_config_loads_and_its_workers_share_its_envs(name):
    cfg = PolicyTrainConfig.load(CONFIGS / name)  # unknown or misspelt keys, at any level, are refused here
    d = cfg.distill_config()
    if d is not None and d.workers:
        assert cfg.num_envs % d.workers == 0, (cfg.num_envs, d.workers)
