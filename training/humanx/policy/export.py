"""policy.onnx + policy.json from a trained rsl-rl actor, checked against PyTorch before writing.

The actor's observation normaliser is part of the graph (rsl-rl's ONNX export),
so the browser feeds raw observations built from the layout in policy.json.
onnxruntime-web 1.30 refuses IR > 13 (DESIGN.md), hence the IR pin.

`export_ensemble` averages the actions of several exported policies in one graph
(the page loads it as any policy.onnx). Two students of one DAgger buffer err
differently: averaged, they tracked more test clips than either (docs/policy,
"A refit of the buffer, and two students averaged").
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np
import onnx
from google.protobuf.message import DecodeError
from onnx import compose, helper
import onnxruntime as ort
import torch
from tensordict import TensorDict

from .spec import PolicySpec, leash_json, reach_json, spec_to_json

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


def _interface(sidecar: dict) -> dict:
    """A sidecar without what records how it was made (its training, its onnx file, each rule's set_by): what two
    policies must share to be averaged. A leash set in training and one set after export by `humanx policy-leash`
    are the same rule."""
    def strip(x):
        return {k: strip(v) for k, v in x.items() if k != "set_by"} if isinstance(x, dict) else x

    return strip({k: v for k, v in sidecar.items() if k not in ("onnx", "training")})


def export_ensemble(members: list[Path], out_dir: Path, atol: float = 1e-5) -> tuple[Path, Path]:
    """One policy.onnx whose actions are the mean of the members' (exported policies with equal sidecars but for
    their training record), checked against the members in onnxruntime before writing."""
    from ..data.clip import DataError

    if len(members) < 2:
        raise DataError("an ensemble needs at least two policies")
    sidecars, models, names, records = [], [], [], []
    for m in members:
        file, k = split_member(Path(m))
        try:
            sidecars.append(json.loads(file.with_suffix(".json").read_text()))
            models.append(onnx.load(str(file)))
            onnx.checker.check_model(models[-1])
        except (OSError, ValueError, DecodeError, onnx.checker.ValidationError) as e:
            raise DataError(f"{m}: not a policy.onnx with a readable policy.json beside it ({type(e).__name__})") from None
        if k is not None:  # the k-th input of the ensemble's Mean (its names may hold an earlier ensemble's prefix)
            means = [n for n in models[-1].graph.node if n.op_type == "Mean" and "actions" in n.output]
            if not means or k >= len(means[0].input):
                raise DataError(f"{m}: no member {k} in it")
            models[-1] = onnx.utils.Extractor(onnx.shape_inference.infer_shapes(models[-1])).extract_model(["obs"], [means[0].input[k]])
        name, record = str(m), sidecars[-1].get("training", {})
        if k is not None and "member_training" in record:  # member k's own record, not its ensemble's
            name, record = record["members"][k], record["member_training"][k]
        names.append(name)
        records.append(record)
    interface = [_interface(c) for c in sidecars]
    for m, c in zip(members[1:], interface[1:]):
        if c != interface[0]:
            raise DataError(f"{m}: its policy.json differs from {members[0]}'s (observation, actions or model); not averaged")
    merged = None
    for i, model in enumerate(models):
        model = compose.add_prefix(model, f"m{i}_")
        merged = model if merged is None else compose.merge_models(merged, model, io_map=[])
    graph = merged.graph
    inputs = {f"m{i}_obs" for i in range(len(models))}
    for node in graph.node:  # every member reads the one input
        node.input[:] = ["obs" if x in inputs else x for x in node.input]
    del graph.input[1:]
    graph.input[0].name = "obs"
    outs = list(graph.output)
    graph.node.append(helper.make_node("Mean", [o.name for o in outs], ["actions"]))
    result = onnx.ValueInfoProto()
    result.CopyFrom(outs[0])
    result.name = "actions"
    del graph.output[:]
    graph.output.append(result)
    merged.ir_version = min(merged.ir_version, MAX_IR_VERSION)
    onnx.checker.check_model(merged)
    data = merged.SerializeToString()

    obs = np.random.default_rng(0).standard_normal((64, interface[0]["observation"]["size"])).astype(np.float32)
    run = lambda sess: np.concatenate([sess.run(None, {"obs": obs[i : i + 1]})[0] for i in range(len(obs))])  # noqa: E731
    expect = np.mean([run(ort.InferenceSession(m.SerializeToString(), providers=["CPUExecutionProvider"])) for m in models],
                     axis=0)
    err = float(np.abs(run(ort.InferenceSession(data, providers=["CPUExecutionProvider"])) - expect).max())
    if err > atol:
        raise RuntimeError(f"ensemble differs from its members' mean by {err:.2e} (> {atol:.0e}); not written")

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    onnx_path, json_path = out_dir / "policy.onnx", out_dir / "policy.json"
    sidecar = dict(sidecars[0])
    sidecar["onnx"] = {**sidecars[0]["onnx"], "ir_version": merged.ir_version, "max_abs_diff_vs_members_mean": err}
    sidecar["onnx"].pop("max_abs_diff_vs_torch", None)
    sidecar["training"] = {"task": "the mean of several policies' actions", "members": names,
                           "iterations": max(int(r.get("iterations", 0)) for r in records),  # PPO's, as for one policy
                           "member_training": records}
    text = json.dumps(sidecar, indent=1, allow_nan=False) + "\n"
    onnx_path.write_bytes(data)
    json_path.write_text(text)
    return onnx_path, json_path


def split_member(path: Path) -> tuple[Path, int | None]:
    """`policy.onnx#k` (member k of an ensemble, on its own) -> (policy.onnx, k); a plain path -> (path, None)."""
    from ..data.clip import DataError

    name, hash_, k = Path(path).name.partition("#")
    if hash_ and not k.isdigit():
        raise DataError(f"{path}: a member is named by its number (policy.onnx#0, #1, ...)")
    return Path(path).with_name(name), int(k) if hash_ else None


def actor_from_onnx(path: Path, member: int | None = None) -> dict[str, np.ndarray]:
    """The actor an exported policy.onnx holds (one `member` of an ensemble), as rsl-rl names its parameters: the
    normaliser's mean and denominator (std + eps) and each layer's weight and bias, read from the graph's Sub, Div
    and Gemm nodes in order. The inverse of export_policy, so that a run can start from the shipped files on a
    machine that has none of the runs behind them."""
    from ..data.clip import DataError

    try:
        model = onnx.load(str(path))
    except (OSError, DecodeError) as e:
        raise DataError(f"{path}: not a readable policy.onnx ({type(e).__name__})") from None
    values = {i.name: onnx.numpy_helper.to_array(i) for i in model.graph.initializer}
    prefix = "" if member is None else f"m{member}_"
    nodes = [n for n in model.graph.node if n.output[0].startswith(prefix) and n.op_type in ("Sub", "Div", "Gemm")]
    subs, divs, gemms = ([n for n in nodes if n.op_type == op] for op in ("Sub", "Div", "Gemm"))
    if member is None and any(n.op_type == "Mean" for n in model.graph.node):
        raise DataError(f"{path}: an ensemble; name one of its members (policy.onnx#0, #1, ...)")
    if len(subs) != 1 or len(divs) != 1 or not gemms:
        raise DataError(f"{path}: no policy{'' if member is None else f' member {member}'} in it (one normaliser, then layers)")
    actor = {"obs_normalizer._mean": values[subs[0].input[1]], "denominator": values[divs[0].input[1]]}
    for k, n in enumerate(gemms):
        actor[f"mlp.{2 * k}.weight"], actor[f"mlp.{2 * k}.bias"] = values[n.input[1]], values[n.input[2]]
    return actor


def set_leash(onnx_path: Path, radius: float, return_speed: float, anchor: tuple[str, ...] = ("pelvis",)) -> Path:
    """The reference leash (PolicySpec.ref_leash) into an exported policy's sidecar (`_set_rule`)."""
    return _set_rule(onnx_path, "ref_leash",
                     lambda s: leash_json(radius, return_speed, anchor, tuple(s["observation"]["joints"])),
                     f"humanx policy-leash --radius {radius:g} --return-speed {return_speed:g} --anchor {' '.join(anchor)}")


def set_reach(onnx_path: Path, radius: float) -> Path:
    """The actor's reach (PolicySpec.actor_reach) into an exported policy's sidecar (`_set_rule`)."""
    return _set_rule(onnx_path, "actor_reach", lambda _: reach_json(radius), f"humanx policy-reach --radius {radius:g}")


def _set_rule(onnx_path: Path, name: str, block: Callable[[dict], dict], set_by: str) -> Path:
    """Writes observation[name] of an exported policy's sidecar, everything else kept. Such a rule is how the page and
    the evaluation present the inputs to the policy, not part of the network, so it can be set after training;
    `humanx eval-policy` and the replays then run with it too. A refused value leaves the sidecar as it was."""
    from ..data.clip import DataError

    path = Path(onnx_path).with_suffix(".json")
    try:
        sidecar = json.loads(path.read_text())
        sidecar["observation"][name] = {**block(sidecar), "set_by": set_by}
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise DataError(f"{path}: not a policy sidecar ({type(e).__name__}: {e})") from None
    except ValueError as e:
        raise DataError(str(e)) from None
    path.write_text(json.dumps(sidecar, indent=1, allow_nan=False) + "\n")
    return path
