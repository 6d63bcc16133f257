"""`humanx eval`: the paper's table (Tab. 4-6 layout) on our test split, as JSON + Markdown.

Every method starts from the test clip's own first H frames of both people and
is scored on the frames after them (the frames it produced), against the same
actor motion. Rows: ground truth, nearest-neighbour retrieval, mirror, our
planner (kinematic, `planner.onnx` rolled out as the browser does), each
unconstrained (no prompt) and text-guided (the clip's first text as prompt),
plus rows for interactions generated elsewhere (`--generated`).

Reference sets: FID and FID_cd compare against the REAL reactions of the
validation split (disjoint from train and test), so the ground-truth row's
FID is the finite-sample floor rather than 0 by construction, as in the paper.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..data.clip import ACTOR, REACTOR, Clip, DataError, load_clips
from ..planner.model import ModelConfig
from . import metrics as M
from .features import STRIDE, WINDOW, Evaluator, clip_windows
from .geometry import IV_SAMPLES, interpenetration_volume, pose_geoms, skating_displacements

SETTINGS = ("unconstrained", "text-guided")
POLICY_NOTE = "not available: no policy.onnx (humanx train-policy, then humanx export-policy)"


@dataclass
class Budget:
    clips: int = 0  # test clips, evenly spread over the split; 0 = all (130 in the procedural set: ~3 min)
    iv_every: int = 5  # interpenetration volume on every k-th frame
    iv_samples: int = IV_SAMPLES
    stride: int = 10  # re-plan every S frames (the browser's default)
    history: int = ModelConfig.history  # H: frames given, not scored
    seed: int = 0
    policy: str = ""  # policy.onnx for the physics rows ("" or missing: those rows say not available)


def select(clips: list[Clip], n: int) -> list[Clip]:
    if n <= 0 or n >= len(clips):
        return clips
    return [clips[i] for i in np.linspace(0, len(clips) - 1, n).round().astype(int)]


@dataclass
class Sample:
    """One scored interaction: the clip (actor, heights, texts) and the reactor (T, 22, 3) to judge."""

    clip: Clip
    reactor: np.ndarray
    prompt: str | None


def _positions(s: Sample) -> np.ndarray:
    return np.stack([s.clip.positions[:, ACTOR], s.reactor], 1)


class Reference:
    """Real reactions of the validation split: motion features and key-joint distance frames."""

    def __init__(self, clips: list[Clip], evaluator: Evaluator, H: int):
        w = np.concatenate([clip_windows(c, H) for c in clips])
        self.motion = evaluator.motion_features(w)
        self.cd = np.concatenate([M.contact_distance_features(c.positions[H:]) for c in clips])
        self.clips = len(clips)


def score(samples: list[Sample], ref: Reference, evaluator: Evaluator, budget: Budget) -> dict:
    """All table metrics of one row (a list of samples)."""
    H = budget.history
    rng = np.random.default_rng(budget.seed)
    windows, texts, lowest, skate, iv, cd = [], [], [], [], [], []
    for s in samples:
        pos = M.check_positions(_positions(s), "interaction")[H:]
        if not len(pos):
            raise M.EvalError(f"{s.clip.source}: {len(s.reactor)} frames, all within the {H}-frame given history")
        w = clip_windows(s.clip, H, reactor=s.reactor)
        windows.append(w)
        text = s.prompt or (s.clip.texts[0] if s.clip.texts else None)
        texts += [text] * len(w)
        h_actor, h_reactor = s.clip.heights[ACTOR], s.clip.heights[REACTOR]
        g_r = pose_geoms(pos[:, REACTOR], h_reactor)
        lowest.append(g_r.lowest())
        skate.append(skating_displacements(pos[:, REACTOR], h_reactor))
        frames = np.arange(0, len(pos), budget.iv_every)
        g_a, g_r = pose_geoms(pos[frames, ACTOR], h_actor), pose_geoms(pos[frames, REACTOR], h_reactor)
        iv += [interpenetration_volume(g_a, g_r, t, rng, budget.iv_samples) for t in range(len(frames))]
        cd.append(M.contact_distance_features(pos))
    windows = np.concatenate(windows)
    if len(windows) < 2:
        raise M.EvalError(f"only {len(windows)} motion window(s) of {WINDOW} frames after the {H}-frame history")
    feats = evaluator.motion_features(windows)
    paired = [i for i, t in enumerate(texts) if t]
    cd = np.concatenate(cd)
    low = np.concatenate(lowest)
    return {
        "FID": M.fid(feats, ref.motion),
        "Diversity": M.diversity(feats, seed=budget.seed),
        "MMDist": M.mmdist(feats[paired], evaluator.text_features([texts[i] for i in paired])) if paired else None,
        "Penetration_cm": M.penetration_cm(low),
        "Skating_cm": M.skating_cm(np.concatenate(skate)),
        "Floating_cm": M.floating_cm(low),
        "IV_litres": float(np.mean(iv) * 1e3),
        "FID_cd": M.fid(cd, ref.cd),
        "Div_cd": M.diversity(cd, seed=budget.seed),
        "samples": {"interactions": len(samples), "motion_windows": len(windows), "frames": int(len(low)),
                    "iv_frames": len(iv), "diversity_S_d": min(M.DIVERSITY_SAMPLES, len(windows)),
                    "div_cd_S_d": min(M.DIVERSITY_SAMPLES, len(cd))},
    }


# --- the methods -------------------------------------------------------------


def rollout(method, clips: list[Clip], budget: Budget, setting: str) -> list[Sample]:
    from ..planner.react import react

    rows = []
    for c in clips:
        prompt = c.texts[0] if setting == "text-guided" and c.texts else None
        rows.append(Sample(c, react(method, c, prompt, budget.stride, "clip"), prompt))
    return rows


def planner_latency(model: Path) -> dict:
    """ms per full plan (all DDIM steps, batch 1), native onnxruntime, 1 thread: as `humanx bench-planner`."""
    from ..planner.export import plan_latency

    meta = json.loads(model.with_suffix(".json").read_text())
    mc = ModelConfig(**{k: meta["network"][k] for k in ModelConfig.__dataclass_fields__})
    data = model.read_bytes()
    steps = meta["diffusion"]["steps"]
    return {"unconstrained": plan_latency(data, mc, steps, 1.0)["p50_ms"],
            "text-guided": plan_latency(data, mc, steps, meta["cfg_scale"])["p50_ms"]}


def _with_reactor_height(clip: Clip, height: float) -> tuple[float, float]:
    """The clip's heights with the reactor's replaced: a simulated reactor is the sim's humanoid."""
    h = list(clip.heights)
    h[REACTOR] = height
    return tuple(h)


def run_methods(test: list[Clip], train: list[Clip], model: Path | None, budget: Budget, log=print) -> list[dict]:
    """-> rows {method, setting, samples, ms_per_plan, note}."""
    from ..planner.train import text_table
    from .baselines import Retrieval, mirror_reactor

    rows = []
    gt = [Sample(c, c.positions[:, REACTOR], None) for c in test]
    for setting in SETTINGS:
        rows.append({"method": "Ground truth", "setting": setting, "ms_per_plan": None, "samples": gt,
                     "note": "the recorded reaction: the same motion in both settings"})
    t0 = time.perf_counter()
    nn = Retrieval(train, budget.history, ModelConfig.future, text_table(train))
    log(f"retrieval database: {len(nn.keys)} training windows ({time.perf_counter() - t0:.0f} s)")
    for setting in SETTINGS:
        nn.plan_ms.clear()
        samples = rollout(nn, test, budget, setting)
        rows.append({"method": "NN retrieval", "setting": setting, "samples": samples,
                     "ms_per_plan": float(np.median(nn.plan_ms))})
    mirror = [Sample(c, mirror_reactor(c, budget.history), None) for c in test]
    for setting in SETTINGS:
        rows.append({"method": "Mirror", "setting": setting, "samples": mirror, "ms_per_plan": None,
                     "note": "ignores the prompt: both settings are the same motion"})
    kinematic = {}
    if model is not None:
        from ..planner.react import Planner

        planner = Planner(model, seed=budget.seed)
        latency = planner_latency(model)
        for setting in SETTINGS:
            kinematic[setting] = rollout(planner, test, budget, setting)
            rows.append({"method": "Human-X planner (kinematic)", "setting": setting,
                         "samples": kinematic[setting], "ms_per_plan": latency[setting]})
        log(f"planner rollouts done ({len(test)} clips x 2 settings)")
    policy = Path(budget.policy) if budget.policy else None
    for setting in SETTINGS:
        row = {"method": "Human-X planner + tracking policy (physics)", "setting": setting, "samples": None,
               "ms_per_plan": None, "note": POLICY_NOTE}
        if policy is not None and policy.is_file() and setting in kinematic:
            from ..policy.evaluate import physics_reactors

            t0 = time.perf_counter()
            ks = kinematic[setting]
            sims, up, height = physics_reactors([k.clip for k in ks], [k.reactor for k in ks], policy)
            row.update(samples=[Sample(replace(k.clip, heights=_with_reactor_height(k.clip, height)), x, k.prompt)
                                for k, x in zip(ks, sims)],
                       ms_per_plan=latency[setting],
                       note=f"{policy.name}, no root assist, actor collisions on; stayed up in {sum(up)} of {len(up)} clips")
            log(f"physics rollouts ({setting}): {sum(up)}/{len(up)} stayed up ({time.perf_counter() - t0:.0f} s)")
        rows.append(row)
    return rows


# --- interactions generated elsewhere ------------------------------------------


def load_generated(path: Path, test_path: Path) -> Sample:
    """A motion JSON: (T, 2, 22, 3) both people (the page's clip format, e.g. recorded in the browser), or
    (T, 22, 3) reactor from `humanx react`, whose actor is clip `actor_clip` of its `actor_source`."""
    from ..planner.react import load_actor

    try:
        d = json.loads(Path(path).read_text())
        pos = np.asarray(d["positions"], np.float32)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise DataError(f"{path}: not a motion JSON with 'positions' ({type(e).__name__}: {e})") from None
    prompt = d.get("prompt") or None
    if pos.ndim == 4:
        clip = Clip(pos, list(d.get("texts", [])) or ([prompt] if prompt else []), d.get("kind", "unknown"),
                    source=str(path))
        return Sample(clip, pos[:, REACTOR], prompt)
    source = Path(d.get("actor_source") or test_path)
    index = int(d.get("actor_clip", 0))
    clip = load_actor(source, index)
    if len(pos) != clip.frames or pos.shape[1:] != clip.positions.shape[2:]:
        raise DataError(f"{path}: reactor {pos.shape} does not match clip {index} of {source} ({clip.frames} frames)")
    return Sample(clip, pos, prompt)


# --- output -------------------------------------------------------------------

COLUMNS = [("FID", "FID ↓", 3), ("Diversity", "Div. →", 3), ("MMDist", "MMDist ↓", 3), ("Penetration_cm", "Pene. ↓ (cm)", 3),
           ("Skating_cm", "Skat. ↓ (cm/frame)", 3), ("Floating_cm", "Float. ↓ (cm)", 3), ("IV_litres", "IV ↓ (L)", 3),
           ("FID_cd", "FID_cd ↓", 3), ("Div_cd", "Div_cd →", 3), ("ms_per_plan", "ms/plan", 2)]


def markdown_table(rows: list[dict]) -> str:
    lines = ["| Method | Setting | " + " | ".join(c[1] for c in COLUMNS) + " |", "|---|---|" + "---:|" * len(COLUMNS)]
    for r in rows:
        if r.get("metrics") is None:
            lines.append(f"| {r['method']} | {r['setting']} | {r.get('note', '')} |" + " |" * (len(COLUMNS) - 1))
            continue
        vals = {**r["metrics"], "ms_per_plan": r.get("ms_per_plan")}
        cells = ["–" if vals.get(k) is None else f"{vals[k]:.{n}f}" for k, _, n in COLUMNS]
        lines.append(f"| {r['method']} | {r['setting']} | " + " | ".join(cells) + " |")
    notes = [f"- {r['method']}, {r['setting']}: {r['note']}" for r in rows
             if r.get("metrics") is not None and r.get("note") and "physics" in r["method"]]
    return "\n".join(lines) + "\n" + ("\n" + "\n".join(notes) + "\n" if notes else "")


def update_doc(doc: Path, name: str, body: str) -> bool:
    """Replace the text between `<!-- name:start -->` and `<!-- name:end -->` in doc; False if doc lacks them."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if not doc.is_file():
        return False
    text = doc.read_text()
    if start not in text or end not in text:
        return False
    head, rest = text.split(start, 1)
    doc.write_text(head + start + "\n" + body.rstrip("\n") + "\n" + end + rest.split(end, 1)[1])
    return True


def describe(meta: dict, command: str) -> str:
    """The lines above the table in docs/results.md: what produced it, on what."""
    planner = (f"planner `{Path(meta['model']).name}` after {meta['model_training']} training iterations"
               if meta["model"] else "no planner")
    return (f"Produced by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: "
            f"{meta['test_clips']} of the {meta['test_clips_in_split']} test clips ({meta['test']}); "
            f"reference {meta['reference']}; {planner}; {meta['seconds']:.0f} s on this machine.\n\n")


def evaluate(test_path: Path, data_dir: Path, model: Path | None, out_json: Path, out_md: Path, budget: Budget,
             generated: list[Path] = (), evaluator_path: Path | None = None, log=print) -> dict:
    from .features import CHECKPOINT, load_evaluator

    t0 = time.perf_counter()
    evaluator, ev_info = load_evaluator(evaluator_path or CHECKPOINT)
    all_test = load_clips(test_path)
    test = select(all_test, budget.clips)
    val, train = load_clips(data_dir / "val.npz"), load_clips(data_dir / "train.npz")
    ref = Reference(val, evaluator, budget.history)
    rows = run_methods(test, train, model, budget, log)
    if generated:  # one row: a set metric over a single motion would mean little
        samples = [load_generated(g, test_path) for g in generated]
        prompted = sum(s.prompt is not None for s in samples)
        setting = "text-guided" if prompted == len(samples) else "unconstrained" if not prompted else "mixed"
        rows.append({"method": f"generated ({len(samples)} files)", "setting": setting, "samples": samples,
                     "ms_per_plan": None, "files": [str(g) for g in generated]})
    cache: dict[int, dict] = {}  # the mirror's two settings are one set of samples
    for r in rows:
        if r["samples"] is not None:
            key = id(r["samples"])
            if key not in cache:
                cache[key] = score(r["samples"], ref, evaluator, budget)
            r["metrics"] = cache[key]
        log(f"scored {r['method']} / {r['setting']}")
    meta = {
        "test": str(test_path), "test_clips": len(test), "test_clips_in_split": len(all_test),
        "reference": f"{data_dir / 'val.npz'} ({ref.clips} clips, {len(ref.motion)} windows, {len(ref.cd)} frames)",
        "model": None if model is None else str(model),
        "model_training": None if model is None else json.loads(model.with_suffix(".json").read_text())["training"].get("iterations"),
        "budget": asdict(budget), "window_frames": WINDOW, "window_stride": STRIDE,
        "evaluator": {k: ev_info.get(k) for k in ("command", "val", "train_seconds")},
        "seconds": round(time.perf_counter() - t0, 1),
    }
    result = {"meta": meta, "rows": [{k: v for k, v in r.items() if k != "samples"} for r in rows]}
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps(result, indent=1))
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text(markdown_table(result["rows"]))
    return result
