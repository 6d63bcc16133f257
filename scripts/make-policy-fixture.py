"""Fixture for the browser policy test, computed by the training environment.

A few states of `TrackingEnv` (procedural test clips, some random control steps
in): the model's qpos/qvel, the reference's next K qpos frames, the actor's
key-joint window, the observation `TrackingEnv.observe` builds from them, the
actions the given policy.onnx answers and the PD targets they make (the policy's
sidecar decides the base: `PolicySpec.pd_base`) -> tests/integration/policy-parity.fixture.json.
The browser test loads the same state into MuJoCo WASM, rebuilds the observation
with workers/physics/policy.ts and runs policy.onnx in onnxruntime-web.

The env reads positions right after mj_step (one substep stale, in training and
in the page alike); here every state is mj_forward-ed first, so that the
fixture's state and its observation agree exactly.

Usage: python scripts/make-policy-fixture.py [--policy public/models/policy.onnx] [--data data/procedural/test.npz]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort

from humanx.data.clip import load_clips
from humanx.policy.env import EnvConfig, TrackingEnv
from humanx.policy.evaluate import policy_spec
from humanx.policy.obs import self_features
from humanx.policy.reference import build_reference_set

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", default=str(ROOT / "public/models/policy.onnx"))
    ap.add_argument("--data", default=str(ROOT / "data/procedural/test.npz"))
    ap.add_argument("--out", default=str(ROOT / "tests/integration/policy-parity.fixture.json"))
    args = ap.parse_args()

    spec = policy_spec(ROOT / "public/models/humanoid.xml", Path(args.policy))  # the interface it was trained with
    # without the sidecar's reference leash: the browser test gives the reference from t+1 on, so it has no present
    # frame to leash to (both sides' leash has its own tests: test_policy_recovery.py, tests/integration/policy.test.ts)
    spec = dataclasses.replace(spec, ref_leash=0.0, ref_leash_return=0.0)
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    clips = [c for c in load_clips(Path(args.data)) if c.kind in ("handshake", "push", "walk_at")][:6]
    refs = build_reference_set(model, spec, clips)
    env = TrackingEnv(spec, refs, EnvConfig(num_envs=3, assist=0.5, mismatch_prob=0.0, actor_noise=0.02, seed=7))
    rng = np.random.default_rng(7)
    for _ in range(12):
        env.step(rng.normal(0, 0.3, (3, model.nu)))
    for d in env.datas:
        mujoco.mj_forward(model, d)
    st = env._gather()
    env.feat[:] = self_features(st["pos"], st["rot"], st["vel"], st["angvel"])
    obs = env.observe()

    sess = ort.InferenceSession(args.policy, providers=["CPUExecutionProvider"])
    actions = np.concatenate([sess.run(None, {sess.get_inputs()[0].name: o[None]})[0] for o in obs])
    states = []
    for i, d in enumerate(env.datas):
        # every frame up to the furthest observed one: the page samples its reference at the offsets itself
        fut = [int(env._clip_frame(np.array([i]), k)[0]) for k in range(1, max(spec.ref_offsets) + 1)]
        states.append({
            "qpos": d.qpos.tolist(), "qvel": d.qvel.tolist(),
            "ref_qpos": refs.qpos[fut].tolist(),  # reactor qpos (free joint + hinges) at t+1..t+max(ref_offsets)
            "actor_real": env.real_hist[i][:, env.key].tolist(),  # T x key x 3, Z-up, oldest first
            "actor_plan": refs.actor[[int(env._clip_frame(np.array([i]), o)[0]) for o in range(-spec.actor_window + 1, 1)]][:, env.key].tolist(),
            "obs": obs[i].tolist(), "actions": actions[i].tolist(),
            "ctrl": spec.actions_to_ctrl(actions[i], spec.pd_base(*refs.qpos[fut[:2]][:, env.act_qpos])).tolist(),
        })
    # The actor's reach (observation.actor_reach) on state 0 with both actor windows moved far off: what the browser's
    # rule must give too (the shipped sidecar may have it off).
    away, reach = np.array([20.0, -12.0, 0.0]), 3.0
    env.spec = dataclasses.replace(spec, actor_reach=reach)
    env.refs = dataclasses.replace(refs, actor=refs.actor + away)
    env.real_hist += away
    far_actor = {"state": 0, "away": away.tolist(), "radius": reach, "obs": env.observe()[0].tolist()}
    fixture = {
        "about": "scripts/make-policy-fixture.py: TrackingEnv states (mj_forward-ed), their observation and policy.onnx's "
                 "actions; MuJoCo Z-up; the browser test rebuilds both (workers/physics/policy.ts)",
        "policy_sha256": hashlib.sha256(Path(args.policy).read_bytes()).hexdigest(),
        "model_sha256": hashlib.sha256(Path(spec.xml_path).read_bytes()).hexdigest(),
        "root_qpos": int(model.jnt_qposadr[model.joint("root").id]),
        "lead_max": spec.lead_max,
        "states": states,
        "far_actor": far_actor,
    }
    Path(args.out).write_text(json.dumps(fixture) + "\n")
    print(f"wrote {args.out} ({len(states)} states, policy {Path(args.policy).name})")


if __name__ == "__main__":
    main()
