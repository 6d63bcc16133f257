"""PPO (rsl-rl) + AMP on the batched env: a short standing-with-assist run must improve the policy.

Actions are residuals on the reference's PD targets, so the zero-initialised policy
starts as the PD tracker, which already stands with the assist: nothing to learn.
Here the policy starts with rsl-rl's default (random) output layer instead, i.e.
random joint offsets of ~0.1 rad, and PPO has to learn to undo them. About 30 CPU
seconds (40 iterations x 16 envs x 24 control steps). The score is the
deterministic policy's mean reward on a fixed evaluation env (same resets) without
r_amp, before vs after training, so neither exploration noise nor the changing
discriminator decides the outcome; the run is deterministic for a seed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import onnxruntime as ort

from humanx.cli import MODELS_DIR
from humanx.policy.ppo import PPOConfig, smoke


def test_short_ppo_run_improves_standing_with_assist_and_exports(tmp_path):
    r = smoke(MODELS_DIR / "humanoid.xml", iterations=40, num_envs=16, seed=1, amp=True,
              ppo=PPOConfig(learning_rate=5e-5, init_std=0.1, zero_init_mean=False), export_dir=tmp_path, log=lambda _: None)
    assert all(math.isfinite(h["reward"]) and math.isfinite(h["amp_loss"]) for h in r["history"])
    assert r["eval_after"] > r["eval_before"] + 0.02, (r["eval_before"], r["eval_after"])

    # the exported graph runs in onnxruntime at the IR the browser accepts, on the spec's layout
    sidecar = json.loads((tmp_path / "policy.json").read_text())
    assert sidecar["onnx"]["ir_version"] <= 13 and sidecar["onnx"]["max_abs_diff_vs_torch"] < 1e-4
    sess = ort.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    obs = np.zeros((1, sidecar["observation"]["size"]), dtype=np.float32)
    (actions,) = sess.run(None, {"obs": obs})
    assert actions.shape == (1, len(sidecar["action"]["actuators"])) and np.all(np.isfinite(actions))
    assert sidecar["training"]["eval_reward_after"] == r["eval_after"]
