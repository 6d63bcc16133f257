"""policy.onnx + policy.json from a trained rsl-rl actor, checked against PyTorch before writing.

The actor's observation normaliser is part of the graph (rsl-rl's ONNX export),
so the browser feeds raw observations built from the layout in policy.json.
onnxruntime-web 1.30 refuses IR > 13 (DESIGN.md), hence the IR pin.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from tensordict import TensorDict

from .spec import PolicySpec, spec_to_json

MAX_IR_VERSION = 13


def export_policy(runner, spec: PolicySpec, out_dir: Path, record: dict | None = None, atol: float = 1e-4) -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        runner.export_policy_to_onnx(tmp, "policy.onnx")
        model = onnx.load(str(Path(tmp) / "policy.onnx"))
    model.ir_version = min(model.ir_version, MAX_IR_VERSION)
    onnx.checker.check_model(model)
    data = model.SerializeToString()

    policy = runner.get_inference_policy()
    obs = torch.randn(64, spec.obs_dim, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():  # the runner's device (a GPU run's), compared on the CPU
        expect = policy(TensorDict({"policy": obs}, batch_size=[64]).to(runner.device)).cpu().numpy()
    sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    got = np.concatenate([sess.run(None, {"obs": obs[i : i + 1].numpy()})[0] for i in range(len(obs))])
    err = float(np.abs(got - expect).max())
    if err > atol:
        raise RuntimeError(f"exported policy differs from PyTorch by {err:.2e} (> {atol:.0e}); not written")

    onnx_path, json_path = out_dir / "policy.onnx", out_dir / "policy.json"
    sidecar = spec_to_json(spec)
    sidecar["onnx"] = {"file": onnx_path.name, "input": "obs", "output": "actions", "ir_version": model.ir_version,
                       "max_abs_diff_vs_torch": err}
    sidecar["training"] = record or {}
    text = json.dumps(sidecar, indent=1, allow_nan=False) + "\n"  # NaN is not JSON: the page could not read it
    onnx_path.write_bytes(data)
    json_path.write_text(text)
    return onnx_path, json_path
