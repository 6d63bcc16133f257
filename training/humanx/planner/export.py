"""Export ONE denoiser call to ONNX (+ the planner.json sidecar; browser fixtures: scripts/make-planner-fixtures.py).

Signature (batch B is dynamic; B = 2 runs a classifier-free-guidance pair in one call):
  inputs   x_t        float32 (B, F, D)  noisy normalised future features
           history    float32 (B, H, D)  normalised history features
           timestep   float32 (B,)       diffusion level t in 0..T-1
           text       float32 (B, 384)   prompt embedding (all-MiniLM-L6-v2, normalised)
           text_mask  float32 (B,)       1 = use the prompt, 0 = no prompt (learned null embedding)
  output   x0         float32 (B, F, D)  predicted clean normalised future
The browser runs the DDIM loop of the sidecar's `diffusion` around it.
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch

from ..body import JOINT_NAMES
from ..data.clip import DataError
from . import representation as R
from .diffusion import Diffusion
from .model import Denoiser, ModelConfig, flops_per_call
from .train import TrainConfig

VERSION = 1
IR_VERSION = 13  # onnxruntime-web 1.30 refuses IR 14 (onnx 1.23's default)
OPSET = 17
INPUTS = ["x_t", "history", "timestep", "text", "text_mask"]
PARITY_TOL = 1e-4


def load_checkpoint(path: Path):
    """-> (model in eval mode, TrainConfig, Normalizer, checkpoint dict)."""
    try:
        s = torch.load(path, weights_only=False)
        cfg = TrainConfig.from_dict(s["config"])
    except FileNotFoundError:
        raise DataError(f"{path}: no such checkpoint") from None
    except Exception as e:
        raise DataError(f"{path}: not a planner checkpoint ({type(e).__name__}: {e})") from None
    model = Denoiser(cfg.model)
    model.load_state_dict(s["model"])
    model.eval()
    return model, cfg, R.Normalizer(s["norm"]["mean"], s["norm"]["std"]), s


def import_onnx(path: Path) -> tuple[dict, ModelConfig, R.Normalizer]:
    """An exported planner back as PyTorch: (state dict, ModelConfig, Normalizer) from planner.onnx and the
    planner.json beside it, checked against onnxruntime like an export, so a shipped model can be fine-tuned
    without its training checkpoint. The exporter names most initialisers after their parameters; a
    Linear's weight is the (transposed) matrix of the MatMul feeding the Add of its named bias, and a
    parameter used as `p[None]` is the one unnamed initialiser of that shape."""
    from onnx import numpy_helper

    path = Path(path)
    try:
        proto = onnx.load(str(path))
        meta = json.loads(path.with_suffix(".json").read_text())
        net = meta["network"]
        mc = ModelConfig(**{k: net[k] for k in ModelConfig.__dataclass_fields__})
        norm = R.Normalizer(torch.tensor(meta["normalisation"]["mean"]), torch.tensor(meta["normalisation"]["std"]))
    except FileNotFoundError as e:
        raise DataError(f"{e.filename}: no such file") from None
    except Exception as e:
        raise DataError(f"{path}: not an exported planner ({type(e).__name__}: {e})") from None
    init = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    made_by = {o: n for n in proto.graph.node for o in n.output}
    adds = {}
    for n in proto.graph.node:
        if n.op_type == "Add":
            for i in n.input:
                adds.setdefault(i, []).append(n)
    model = Denoiser(mc)
    state = {}
    for key, ref in model.state_dict().items():
        shape = tuple(ref.shape)
        found = init.get(key)
        if found is None and key.endswith(".weight"):
            for add in adds.get(key[: -len("weight")] + "bias", []):
                mm = made_by.get(next(i for i in add.input if not i.endswith(".bias")))
                mats = [init[i] for i in mm.input if i in init] if mm is not None and mm.op_type == "MatMul" else []
                if mats:
                    found = mats[0].T
        if found is None:
            same = [a for n, a in init.items() if n.startswith("onnx::") and a.shape == (1, *shape)]
            found = same[0][0] if len(same) == 1 else None
        if found is None or tuple(found.shape) != shape:
            raise DataError(f"{path}: no weights for {key} {list(shape)} in the graph")
        state[key] = torch.from_numpy(np.ascontiguousarray(found))
    model.load_state_dict(state)
    model.eval()
    err = parity_error(model, proto.SerializeToString())
    if err >= PARITY_TOL:
        raise DataError(f"{path}: the weights read back differ from the graph by {err:.2e}")
    return state, mc, norm


def example_inputs(mc: ModelConfig, batch: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    text = rng.standard_normal((batch, mc.text_dim)).astype(np.float32)
    return {
        "x_t": rng.standard_normal((batch, mc.future, mc.feature_dim)).astype(np.float32),
        "history": rng.standard_normal((batch, mc.history, mc.feature_dim)).astype(np.float32),
        "timestep": rng.integers(0, 10, batch).astype(np.float32),
        "text": text / np.linalg.norm(text, axis=1, keepdims=True),
        "text_mask": (np.arange(batch) % 2 == 0).astype(np.float32),
    }


def to_onnx_bytes(model: Denoiser) -> bytes:
    """Trace one call, pin the IR version, and check onnxruntime against PyTorch before returning."""
    import io

    mc = model.cfg
    ex = example_inputs(mc, 2)
    buf = io.BytesIO()
    axes = {n: {0: "batch"} for n in INPUTS + ["x0"]}
    with warnings.catch_warnings():  # the TorchScript exporter's deprecation notes; parity is checked below
        warnings.simplefilter("ignore")
        torch.onnx.export(model, tuple(torch.from_numpy(ex[n]) for n in INPUTS), buf, input_names=INPUTS,
                          output_names=["x0"], dynamic_axes=axes, opset_version=OPSET, dynamo=False)
    proto = onnx.load_from_string(buf.getvalue())
    proto.ir_version = IR_VERSION
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()
    err = parity_error(model, data)
    if err >= PARITY_TOL:
        raise RuntimeError(f"ONNX export differs from PyTorch by {err:.2e} (limit {PARITY_TOL})")
    return data


def session(data: bytes | str, threads: int = 1) -> ort.InferenceSession:
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads  # the browser's WASM planner runs single-threaded
    so.inter_op_num_threads = 1
    return ort.InferenceSession(data, so, providers=["CPUExecutionProvider"])


def parity_error(model: Denoiser, data: bytes) -> float:
    sess = session(data)
    worst = 0.0
    for batch, seed in ((1, 1), (2, 2)):
        ex = example_inputs(model.cfg, batch, seed)
        (onnx_out,) = sess.run(None, ex)
        with torch.no_grad():
            ref = model(*(torch.from_numpy(ex[n]) for n in INPUTS)).numpy()
        worst = max(worst, float(np.abs(onnx_out - ref).max()))
    return worst


def ort_plan(sess, diffusion: Diffusion, history, text, text_mask, x_T, steps: int, cfg_scale: float) -> np.ndarray:
    """The browser's loop in numpy: DDIM (eta 0) over `steps` levels, CFG pair as one batch-2 call."""
    x = x_T
    ts = diffusion.timesteps(steps)
    ab = diffusion.alphas_cumprod.numpy()
    for k, t in enumerate(ts):
        if cfg_scale == 1.0:
            feed = {"x_t": x, "history": history, "timestep": np.full(len(x), t, np.float32), "text": text, "text_mask": text_mask}
            (x0,) = sess.run(None, feed)
        else:
            b = len(x)
            feed = {"x_t": np.concatenate([x, x]), "history": np.concatenate([history, history]),
                    "timestep": np.full(2 * b, t, np.float32), "text": np.concatenate([text, text]),
                    "text_mask": np.concatenate([text_mask, np.zeros_like(text_mask)])}
            (both,) = sess.run(None, feed)
            x0 = both[b:] + cfg_scale * (both[:b] - both[b:])
        if k == len(ts) - 1:
            return x0
        a, a_prev = ab[t], ab[ts[k + 1]]
        eps = (x - np.sqrt(a) * x0) / np.sqrt(1 - a)
        x = (np.sqrt(a_prev) * x0 + np.sqrt(1 - a_prev) * eps).astype(np.float32)
    return x


def plan_latency(data: bytes, mc: ModelConfig, steps: int, cfg_scale: float, repeats: int = 50) -> dict:
    """ms per full plan (all sampler steps) in native onnxruntime, one thread: p50/p95."""
    sess = session(data)
    diffusion = Diffusion()
    ex = example_inputs(mc, 1)
    times = []
    for i in range(repeats + 5):
        t0 = time.perf_counter()
        ort_plan(sess, diffusion, ex["history"], ex["text"], ex["text_mask"], ex["x_t"], steps, cfg_scale)
        if i >= 5:
            times.append((time.perf_counter() - t0) * 1e3)
    return {"p50_ms": float(np.percentile(times, 50)), "p95_ms": float(np.percentile(times, 95)),
            "steps": steps, "cfg_scale": cfg_scale, "threads": 1, "runtime": f"onnxruntime {ort.__version__} CPU"}


# Frames between the page's re-plans unless `export --stride` says otherwise (issue #4's default). It is a
# property of the shipped loop, not of training: a planner trained on windows chained every 40 frames is
# still re-planned every 10 in the page.
PAGE_STRIDE = 10


def sidecar(cfg: TrainConfig, norm: R.Normalizer, ckpt: dict, latency: dict, val: dict, size: int,
            stride: int = PAGE_STRIDE) -> dict:
    from .text import ENCODER_NAME, PACKAGE

    mc = cfg.model
    d = ckpt.get("data", {})
    return {
        "version": VERSION,
        "model": "planner.onnx",
        "signature": {"inputs": {"x_t": ["B", mc.future, mc.feature_dim], "history": ["B", mc.history, mc.feature_dim],
                                 "timestep": ["B"], "text": ["B", mc.text_dim], "text_mask": ["B"]},
                      "output": {"x0": ["B", mc.future, mc.feature_dim]},
                      "notes": "one denoiser call; features normalised with mean/std below; timestep is the float level t"},
        "fps": 30,
        "history": mc.history,
        "future": mc.future,
        "stride_default": stride,
        "frames_per_token": mc.frames_per_token,
        "features": {
            "dim": mc.feature_dim,
            "layout": R.LAYOUT,
            "per_person": [n for n, _ in R.PERSON_FEATURES],
            "people": {"actor": 0, "reactor": 1},
            "canonical_frame": "reactor pelvis ground point (x, z) and heading (yaw about +Y, 0 = facing +Z; "
                               "heading = atan2(-a_z, a_x), a = (l_hip - r_hip) + (l_shoulder - r_shoulder)) "
                               "at the last history frame",
            "local": "joints 1..21 minus pelvis, canonical axes, joint order of skeleton.json",
            "differences": "frame-to-frame, zero at the first history frame; yaw_rate wrapped to [-pi, pi)",
            "field": {"joints": [JOINT_NAMES[j] for j in R.FIELD_JOINTS], "threshold_m": R.FIELD_THRESHOLD,
                      "index": "actor key joint i, reactor key joint j -> i * 6 + j"},
        },
        "normalisation": {"mean": [float(x) for x in norm.mean], "std": [float(x) for x in norm.std]},
        "diffusion": Diffusion(cfg.diffusion_steps).to_dict(cfg.sampler_steps),
        "cfg_scale": cfg.cfg_scale,
        "text_encoder": {"name": ENCODER_NAME, "python_package": PACKAGE, "dim": mc.text_dim,
                         "pooling": "mean, then L2-normalise",
                         "substitutes": "DistilBERT of the paper (a smaller BERT-family sentence encoder)"},
        "network": {**mc.to_dict(), "flops_per_call": flops_per_call(mc), "onnx_bytes": size,
                    "opset": OPSET, "ir_version": IR_VERSION},
        "training": {"data": {**d, "note": "trained on the SYNTHETIC procedural two-person data set, not motion capture"},
                     "iterations": ckpt["iteration"],
                     "phases": {"supervised": cfg.supervised_iters, "mixed": cfg.mixed_iters, "rollout": cfg.rollout_iters},
                     "windows": cfg.windows, "stride": cfg.stride, "init": cfg.init, "batch": cfg.batch,
                     "kind_weights": cfg.kind_weights, "validation": val,
                     **({"long_windows": cfg.long_windows, "long_every": cfg.long_every, "long_data": cfg.long_data}
                        if cfg.long_windows else {})},
        "latency": latency,
    }


def export(checkpoint: Path, out_dir: Path, steps: int | None = None, cfg_scale: float | None = None,
           stride: int | None = None) -> tuple[Path, Path]:
    """steps overrides the DDIM steps the browser runs (training rollouts used cfg.sampler_steps), cfg_scale
    the guidance scale of prompted plans (it does not enter training: the null prompt is trained by dropout),
    stride the frames between the page's re-plans (the sidecar's stride_default; training's is cfg.stride)."""
    model, cfg, norm, ckpt = load_checkpoint(checkpoint)
    stride = PAGE_STRIDE if stride is None else stride
    if not 1 <= stride <= cfg.model.future:
        raise DataError(f"stride {stride} must be in 1..{cfg.model.future} (the planned frames)")
    if not cfg.canonical or cfg.drop_features:
        raise DataError(f"{checkpoint}: an ablation checkpoint (canonical={cfg.canonical}, dropped "
                        f"{list(cfg.drop_features)}); the browser's feature layout assumes neither")
    trained_steps = cfg.sampler_steps
    if steps is not None:
        Diffusion(cfg.diffusion_steps).timesteps(steps)  # validates the range
        cfg.sampler_steps = steps
    if cfg_scale is not None:
        if not cfg_scale > 0:
            raise DataError(f"cfg scale must be positive, got {cfg_scale}")
        cfg.cfg_scale = cfg_scale
    data = to_onnx_bytes(model)
    latency = plan_latency(data, cfg.model, cfg.sampler_steps, cfg.cfg_scale)
    val = _last_validation(Path(checkpoint).parent / "log.csv")
    meta = sidecar(cfg, norm, ckpt, latency, val, len(data), stride)
    meta["training"]["rollout_sampler_steps"] = trained_steps
    out_dir.mkdir(parents=True, exist_ok=True)
    onnx_path, json_path = out_dir / "planner.onnx", out_dir / "planner.json"
    onnx_path.write_bytes(data)
    json_path.write_text(json.dumps(meta, indent=1))
    return onnx_path, json_path


def _last_validation(log: Path) -> dict:
    import csv

    if not log.exists():
        return {}
    rows = [r for r in csv.DictReader(open(log)) if r.get("val_loss")]
    return {k: float(v) for k, v in rows[-1].items() if k.startswith("val_")} if rows else {}


