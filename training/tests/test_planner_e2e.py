"""End to end through the CLI: procedural data -> scheduled training of a tiny planner -> export -> offline reaction."""

import json
import shutil

import numpy as np
import onnx
import pytest

from humanx.cli import main
from humanx.data.bvh import load_bvh_person, write_bvh
from humanx.data.clip import load_clips
from humanx.planner.bench import CONFIG_DIR


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("procedural")
    assert main(["data", "--out", str(out), "--hours", "0.03", "--workers", "1"]) == 0
    return out


def test_generate_train_export_react(tmp_path, data, capsys):
    cfg = json.loads((CONFIG_DIR / "tiny.json").read_text())
    cfg.update(data=str(data), out=str(tmp_path / "run"))
    (tmp_path / "tiny.json").write_text(json.dumps(cfg))
    assert main(["train", "--config", str(tmp_path / "tiny.json"), "--curves", str(tmp_path / "curves.png")]) == 0
    rows = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert len(rows) == 1 + cfg["supervised_iters"] + cfg["mixed_iters"] + cfg["rollout_iters"]
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    head, first, last = rows[0].split(","), rows[1].split(","), rows[-1].split(",")
    i = head.index("loss")
    assert float(last[i]) < float(first[i])
    assert {r.split(",")[1] for r in rows[1:]} == {"supervised", "mixed", "rollout"}

    models = tmp_path / "models"
    assert main(["export", "--checkpoint", str(tmp_path / "run" / "checkpoint.pt"), "--out", str(models)]) == 0
    assert onnx.load(models / "planner.onnx").ir_version <= 13
    meta = json.loads((models / "planner.json").read_text())
    assert meta["training"]["data"]["source"] == ["procedural"]
    assert meta["training"]["iterations"] == len(rows) - 1
    # the page's re-plan stride is the export's, whatever stride training chained its windows at
    from humanx.planner.export import PAGE_STRIDE

    assert meta["stride_default"] == PAGE_STRIDE and meta["training"]["stride"] == cfg.get("stride", 10)
    assert main(["export", "--checkpoint", str(tmp_path / "run" / "checkpoint.pt"), "--out", str(tmp_path / "m7"),
                 "--stride", "7"]) == 0
    assert json.loads((tmp_path / "m7" / "planner.json").read_text())["stride_default"] == 7
    assert main(["export", "--checkpoint", str(tmp_path / "run" / "checkpoint.pt"), "--out", str(tmp_path / "m0"),
                 "--stride", "0"]) != 0

    # the export reads back as PyTorch weights (fine-tuning a shipped model without its checkpoint)
    import torch

    from humanx.planner.export import import_onnx

    state, mc, norm = import_onnx(models / "planner.onnx")
    ckpt = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert mc.to_dict() == ckpt["config"]["model"]
    assert all(torch.allclose(state[k], v, atol=1e-6) for k, v in ckpt["model"].items())
    assert torch.allclose(norm.mean, ckpt["norm"]["mean"]) and torch.allclose(norm.std, ckpt["norm"]["std"])
    tune = dict(cfg, out=str(tmp_path / "tune"), init=str(models / "planner.onnx"), supervised_iters=0, mixed_iters=0,
                rollout_iters=2, windows=4)
    (tmp_path / "tune.json").write_text(json.dumps(tune))
    assert main(["train", "--config", str(tmp_path / "tune.json")]) == 0
    tuned = torch.load(tmp_path / "tune" / "checkpoint.pt", weights_only=False)
    assert tuned["iteration"] == 2 and torch.equal(tuned["norm"]["mean"], ckpt["norm"]["mean"])

    capsys.readouterr()
    assert main(["calm", "--model", str(models / "planner.onnx"), "--seconds", "5", "--seeds", "2"]) == 0
    table = capsys.readouterr().out.splitlines()
    header, last = table[1].split("|"), table[-1].split("|")
    assert last[0].strip() == "5" and len(last) == len(header) == 10 and "turn mean" in header[8]

    # the prompted quality tests offline, with preset embeddings from the prompts.json beside the model
    v = np.random.default_rng(0).standard_normal((2, 384))
    presets = [{"label": k, "text": k, "kind": k, "embedding": (e / np.linalg.norm(e)).tolist()} for k, e in zip(["wave", "handshake"], v)]
    (models / "prompts.json").write_text(json.dumps(presets))
    assert main(["answers", "--model", str(models / "planner.onnx"), "--test", str(data / "train.npz")]) == 0
    out = capsys.readouterr().out
    kinds = [c.kind for c in load_clips(data / "train.npz")]
    assert f"/{kinds.count('wave')} wave clips" in out and f"/{kinds.count('handshake')} handshake clips" in out
    assert kinds.count("walk_at") and f"make way (no prompt, {kinds.count('walk_at')} clips" in out
    assert main(["answers", "--model", str(models / "planner.onnx"), "--test", str(data / "train.npz"),
                 "--start", "standing"]) == 0
    assert "starting from a standing pose" in capsys.readouterr().out
    assert main(["answers", "--model", str(models / "planner.onnx"), "--test", str(data / "train.npz"), "--steps", "1"]) == 0
    assert "1 DDIM steps" in capsys.readouterr().out
    assert main(["calm", "--model", str(models / "planner.onnx"), "--seconds", "1", "--seeds", "1", "--steps", "0"]) == 2
    assert "--steps 0: the planner's sampler takes 1.." in capsys.readouterr().err
    from humanx.planner.react import Planner, react

    clip = load_clips(data / "train.npz")[0]
    x = react(Planner(models / "planner.onnx"), clip, start="standing")
    assert np.ptp(x[:20], axis=0).max() == 0  # standing still for the history
    gap = lambda a, b: np.linalg.norm(a[0, 0, [0, 2]] - b[0, 0, [0, 2]])  # noqa: E731
    assert abs(gap(clip.positions[:, 0], x) - gap(clip.positions[:, 0], clip.positions[:, 1])) < 1e-4
    (models / "prompts.json").write_text(json.dumps(presets[:1]))
    assert main(["answers", "--model", str(models / "planner.onnx"), "--test", str(data / "train.npz")]) == 2
    assert "no handshake preset" in capsys.readouterr().err

    assert main(["react", "--actor", str(data / "test.npz"), "--out", str(tmp_path / "react"),
                 "--model", str(models / "planner.onnx"), "--prompt", "wave back at them"]) == 0
    motion = json.loads((tmp_path / "react" / "test_reactor.json").read_text())
    actor = load_clips(data / "test.npz")[0]
    assert motion["frames"] == actor.frames and np.asarray(motion["positions"]).shape == (actor.frames, 22, 3)

    # an actor-only motion JSON: the reactor starts standing in front of the actor
    (tmp_path / "solo.json").write_text(json.dumps({"positions": actor.positions[:, 0].tolist()}))
    assert main(["react", "--actor", str(tmp_path / "solo.json"), "--out", str(tmp_path / "react"),
                 "--model", str(models / "planner.onnx")]) == 0
    solo = np.asarray(json.loads((tmp_path / "react" / "solo_reactor.json").read_text())["positions"])
    assert len(solo) == actor.frames
    # the BVH written beside the JSON reads back (through the BVH loader) as the same motion
    back, _ = load_bvh_person(tmp_path / "react" / "solo_reactor.bvh")
    assert back.shape == solo.shape and np.abs(back[:20] - solo[:20]).max() < 1e-3 and np.all(np.isfinite(back))

    # the actor of a paired-BVH take
    write_bvh(tmp_path / "actor.bvh", actor.positions[:, 0])
    assert main(["react", "--actor", str(tmp_path / "actor.bvh"), "--out", str(tmp_path / "react"),
                 "--model", str(models / "planner.onnx"), "--prompt", "shake my hand"]) == 0
    assert len(json.loads((tmp_path / "react" / "actor_reactor.json").read_text())["positions"]) == actor.frames


def test_bad_inputs_give_one_line_errors(tmp_path, data, capsys):
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["react", "--actor", str(tmp_path / "bad.json"), "--out", str(tmp_path)]) == 2
    assert "bad.json" in capsys.readouterr().err
    assert main(["train", "--config", str(tmp_path / "bad.json")]) == 2
    assert main(["export", "--checkpoint", str(tmp_path / "none.pt"), "--out", str(tmp_path)]) == 2
    assert "none.pt" in capsys.readouterr().err
    shutil.copy(data / "val.npz", tmp_path / "v.npz")
    assert main(["react", "--actor", str(tmp_path / "v.npz"), "--clip", "99", "--out", str(tmp_path)]) == 2
    assert "no clip 99" in capsys.readouterr().err
