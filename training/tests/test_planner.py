"""The reaction diffusion planner: representation, denoiser, sampler, scheduled training, export, reaction."""

import json

import numpy as np
import onnx
import pytest
import torch

from humanx.body import JOINT_NAMES, KEY_JOINTS, make_skeleton
from humanx.data.clip import ACTOR, REACTOR
from humanx.planner import representation as R
from humanx.planner.diffusion import Diffusion
from humanx.planner.export import IR_VERSION, export, parity_error, to_onnx_bytes
from humanx.planner.model import Denoiser, ModelConfig
from humanx.planner.react import Planner, react, standing_reactor, walking_feet
from humanx.planner.synthetic import synthetic_clips
from humanx.planner.train import TrainConfig, Trainer, schedule_probability, train

TINY = ModelConfig(d_model=32, layers=1, heads=2, frames_per_token=10, dropout=0.0)


@pytest.fixture(scope="module")
def clips():
    return synthetic_clips(6, 180, seed=1)


@pytest.fixture(scope="module")
def table(clips):
    # random unit vectors stand in for prompt embeddings here; the end-to-end test uses the real encoder
    rng = np.random.default_rng(0)
    texts = sorted({t for c in clips for t in c.texts})
    v = rng.standard_normal((len(texts), 384)).astype(np.float32)
    return dict(zip(texts, v / np.linalg.norm(v, axis=1, keepdims=True)))


def tiny_cfg(tmp_path, **kw):
    base = dict(out=str(tmp_path / "run"), model=TINY, supervised_iters=4, mixed_iters=4, rollout_iters=2, batch=8,
                norm_windows=64, val_windows=8, val_fraction=0.34, sampler_steps=3, eval_every=5, checkpoint_every=5, threads=1)
    base.update(kw)
    return TrainConfig(**base)


def rest_pose(x=0.0, z=0.0, yaw=0.0):
    skel = make_skeleton(1.70)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return ((skel.rest - skel.rest[0]) @ rot.T + [x, skel.rest[0, 1], z]).astype(np.float64)


# --- representation ---


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-9), (torch.float32, 1e-5)])
def test_representation_round_trip(clips, dtype, tol):
    w = torch.from_numpy(np.stack([c.positions[10:70] for c in clips[:3]])).to(dtype)
    w[..., 0] += 3.0  # off the origin, so the transform matters
    tf = R.canonical_transform(w[:, 19, REACTOR])
    feats = R.encode(w, tf)
    assert feats.shape == (3, 60, R.FEATURE_DIM)
    assert (R.recover(feats, tf) - w).abs().max() < tol
    # the reactor's last history frame is at the canonical origin, facing +Z
    r = feats[:, 19, slice(*R.LAYOUT["reactor.root"])]
    assert r[:, [0, 2]].abs().max() < tol
    assert R.heading(R.canonical_positions(feats)[:, 19, REACTOR]).abs().max() < 1e-4


def test_anchor_reactor_moves_the_plan_to_continue_the_history(clips):
    w = clips[0].positions
    history, future = w[:20], w[20:60] + np.array([0.03, 0.0, -0.02], np.float32)
    out = R.anchor_reactor(future, history)
    np.testing.assert_allclose(out[0, REACTOR, 0, [0, 2]], (2 * history[-1, REACTOR, 0] - history[-2, REACTOR, 0])[[0, 2]], atol=1e-6)
    shift = out[:, REACTOR] - future[:, REACTOR]
    assert np.linalg.norm(shift[0, 0, [0, 2]]) > 0.02
    np.testing.assert_allclose(shift, np.broadcast_to(shift[0, 0], shift.shape), atol=1e-6)  # rigid, over the floor
    assert np.all(shift[..., 1] == 0)
    np.testing.assert_array_equal(out[:, ACTOR], future[:, ACTOR])


def test_heading_and_layout():
    for yaw in (-2.5, 0.0, 0.4, 3.0):
        assert float(R.heading(torch.from_numpy(rest_pose(yaw=yaw)))) == pytest.approx(yaw, abs=1e-9)
    spans = sorted(R.LAYOUT.values())
    assert spans[0][0] == 0 and spans[-1][1] == R.FEATURE_DIM
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))


def test_interaction_field_on_constructed_poses():
    actor = rest_pose()
    far = rest_pose(z=3.0, yaw=np.pi)
    lw, rw = JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("right_wrist")
    # a reactor turned to face the actor whose right wrist is 5 cm from the actor's left wrist
    near = rest_pose(z=0.5, yaw=np.pi)
    near += actor[lw] + [0.05, 0, 0] - near[rw]
    seq = torch.from_numpy(np.stack([np.stack([actor, far]), np.stack([actor, near])])[None])
    field = R.interaction_field(seq)[0].reshape(2, 6, 6)
    assert field[0].sum() == 0
    keys = KEY_JOINTS["interaction_field"]
    i, j = keys.index("left_wrist"), keys.index("right_wrist")
    assert field[1, i, j] == 1
    d = torch.linalg.norm(seq[0, 1, ACTOR, R.FIELD_JOINTS][:, None] - seq[0, 1, REACTOR, R.FIELD_JOINTS][None], dim=-1)
    assert torch.equal(field[1].bool(), d < R.FIELD_THRESHOLD)


# --- denoiser ---


def test_model_shapes_and_null_text():
    torch.manual_seed(0)
    m = Denoiser(ModelConfig(d_model=32, layers=2, heads=2, frames_per_token=4, dropout=0.0, text_dropout=1.0))
    with torch.no_grad():
        m.null_text.normal_()  # a trained null embedding is not zero
    B = 3
    x, h, t = torch.randn(B, 40, R.FEATURE_DIM), torch.randn(B, 20, R.FEATURE_DIM), torch.tensor([0.0, 4.0, 9.0])
    a, b = torch.randn(B, 384), torch.randn(B, 384)
    m.eval()
    out = m(x, h, t, a, torch.ones(B))
    assert out.shape == (B, 40, R.FEATURE_DIM)
    assert not torch.allclose(out, m(x, h, t, b, torch.ones(B)))  # the prompt matters
    null = m(x, h, t, a, torch.zeros(B))
    assert torch.allclose(null, m(x, h, t, b, torch.zeros(B)))  # mask 0 ignores the prompt
    m.train()  # text_dropout = 1: every training sample sees the null embedding
    assert torch.allclose(m(x, h, t, a, torch.ones(B)), null, atol=1e-6)
    with pytest.raises(ValueError, match="frames_per_token"):
        Denoiser(ModelConfig(frames_per_token=3))


# --- sampler ---


def test_ddim_with_all_steps_and_eta_one_is_the_ddpm_chain():
    d = Diffusion(10)
    denoise = lambda x, t: 0.6 * x + 0.1 * t[:, None].double() - 0.3  # noqa: E731  trivial but t- and x-dependent
    g = torch.Generator().manual_seed(0)
    noise = [torch.randn(4, 5, generator=g, dtype=torch.float64) for _ in range(10)]
    ddpm = d.ddpm_sample(denoise, noise)
    ddim = d.ddim_sample(denoise, noise[0], steps=10, eta=1.0, noise=noise)
    assert torch.allclose(ddpm, ddim, atol=1e-10)
    assert not torch.allclose(d.ddim_sample(denoise, noise[0], steps=10, eta=0.0), ddpm)


def test_ddim_steps_and_constant_denoiser():
    d = Diffusion(10)
    assert d.timesteps(10) == list(range(9, -1, -1)) and d.timesteps(1) == [9] and d.timesteps(4)[-1] == 0
    target = torch.full((2, 3), 0.7, dtype=torch.float64)
    for steps in (1, 3, 10):
        assert torch.allclose(d.ddim_sample(lambda x, t: target, torch.randn(2, 3, dtype=torch.float64), steps), target)
    with pytest.raises(ValueError):
        d.timesteps(11)
    assert d.alphas_cumprod[-1] < 1e-3 and torch.all(d.alphas_cumprod[1:] < d.alphas_cumprod[:-1])


# --- scheduled training ---


def test_schedule_probability(tmp_path):
    cfg = tiny_cfg(tmp_path, supervised_iters=100, mixed_iters=50, rollout_iters=20)
    assert [schedule_probability(i, cfg) for i in (0, 99, 100, 125, 149, 150, 169)] == [0, 0, 0, 0.5, 49 / 50, 1, 1]


@pytest.mark.parametrize("stride", [10, 40])
def test_mixed_phase_feeds_the_models_own_samples_back(tmp_path, clips, table, stride):
    # p = 1, weights frozen; stride 40 = F is the paper's chaining of whole windows
    cfg = tiny_cfg(tmp_path, lr=0.0, supervised_iters=0, mixed_iters=0, rollout_iters=1, stride=stride)
    tr = Trainer(cfg, clips, table)
    tr.rng = np.random.default_rng(5)
    gen_state = tr.gen.get_state()
    out = tr.train_iteration()
    assert out["p"] == 1.0
    # replay: the same segments, and the rollout sample window 1 produced from the same noise
    tr.rng = np.random.default_rng(5)
    seg, text, mask = tr.train_windows.sample(cfg.batch, tr.rng)
    H, F = cfg.model.history, cfg.model.future
    from humanx.planner.train import sample_plan, window_features

    h, _, tf = window_features(seg[:, :H], seg[:, H : H + F], tr.norm)
    tr.gen.set_state(gen_state)
    plan = sample_plan(tr.model, tr.diffusion, h, text, mask, cfg.sampler_steps, generator=tr.gen)
    S, kept = stride, min(stride, H)  # the window's first S frames continue the history
    assert seg.shape[1] == H + (cfg.windows - 1) * S + F
    sampled = R.recover(tr.norm.inverse(plan), tf)[:, S - kept : S]
    hist2 = out["histories"][1]
    assert torch.allclose(hist2[:, -kept:, REACTOR], sampled[:, :, REACTOR], atol=1e-5)
    assert torch.equal(hist2[:, : H - kept], seg[:, S : H])  # the older frames: the GT history, moved on
    assert torch.equal(hist2[:, :, ACTOR], seg[:, S : H + S, ACTOR])  # the real actor, not ŷ
    assert (hist2[:, -kept:, REACTOR] - seg[:, H + S - kept : H + S, REACTOR]).abs().max() > 1e-2  # not ground truth
    tr.iteration, tr.cfg.supervised_iters = 0, 10  # p = 0: ground truth all the way
    tr.rng = np.random.default_rng(5)
    out0 = tr.train_iteration()
    assert out0["p"] == 0.0
    assert torch.equal(out0["histories"][1], seg[:, S : S + H]) and torch.equal(out0["histories"][2], seg[:, 2 * S : 2 * S + H])


def test_long_windows_chain_many_plans_on_the_long_clips_every_few_iterations(tmp_path, table):
    from humanx.data.clip import DataError

    short, long = synthetic_clips(6, 180, seed=1), synthetic_clips(3, 400, seed=1)
    H, F, S = TINY.history, TINY.future, 10
    cfg = tiny_cfg(tmp_path, supervised_iters=0, mixed_iters=0, rollout_iters=3, windows=2, long_windows=20, long_every=3,
                   stride=S)
    tr = Trainer(cfg, short + long, table)
    L = H + 19 * S + F
    assert 180 < L <= 400 and tr.long_windows.length == L
    assert tr.long_windows.clips and all(c.frames == 400 for c in tr.long_windows.clips)
    chained = [len(tr.train_iteration()["histories"]) for _ in range(3)]
    assert chained == [2, 2, 20]  # the long_every-th iteration, counted from 1
    with pytest.raises(DataError, match="no clip is at least"):
        Trainer(cfg, short, table)


def test_long_data_keeps_the_long_clips_out_of_the_ordinary_windows(tmp_path, table):
    from humanx.data.clip import save_clips

    short, long = synthetic_clips(6, 180, seed=1), synthetic_clips(3, 400, seed=2)
    cfg = tiny_cfg(tmp_path, supervised_iters=0, mixed_iters=0, rollout_iters=3, windows=2, long_windows=20, long_every=3,
                   stride=10)
    mixed = Trainer(cfg, short + long, table)  # without long_data, the long clips are drawn by both
    assert any(c.frames == 400 for c in mixed.train_windows.clips)
    save_clips(tmp_path / "long.npz", long)
    cfg.long_data = str(tmp_path / "long.npz")
    tr = Trainer(cfg, short, table)
    assert all(c.frames == 180 for c in tr.train_windows.clips)
    assert len(tr.long_windows.clips) == 3 and all(c.frames == 400 for c in tr.long_windows.clips)
    assert tr.data_description["long_clips"] == 3
    assert [len(tr.train_iteration()["histories"]) for _ in range(3)] == [2, 2, 20]


def test_training_reduces_loss(tmp_path, clips, table):
    cfg = tiny_cfg(tmp_path, supervised_iters=80, mixed_iters=0, rollout_iters=0, lr=3e-3, windows=1)
    tr = Trainer(cfg, clips, table)
    before = tr.validate()["val_loss"]
    for _ in range(80):
        tr.train_iteration()
    after = tr.validate()["val_loss"]
    assert after < 0.7 * before, (before, after)


def test_resume_continues_the_iteration_count(tmp_path, clips, table):
    full = tiny_cfg(tmp_path, out=str(tmp_path / "a"))
    train(full, clips=clips, text_embeddings=table, progress=False)
    part = tiny_cfg(tmp_path, out=str(tmp_path / "b"))
    train(part, clips=clips, text_embeddings=table, progress=False, stop_at=6)
    assert torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["iteration"] == 6
    train(part, resume=True, clips=clips, text_embeddings=table, progress=False)
    a = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)
    assert b["iteration"] == full.total_iters
    for k in a["model"]:  # same RNG streams: resuming is indistinguishable from not stopping
        assert torch.allclose(a["model"][k], b["model"][k], atol=1e-6), k
    rows = (tmp_path / "b" / "log.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(full.total_iters))
    assert json.loads((tmp_path / "b" / "config.json").read_text())["supervised_iters"] == 4


# --- export and offline reaction ---


@pytest.fixture(scope="module")
def exported(tmp_path_factory, clips, table):
    tmp = tmp_path_factory.mktemp("exp")
    cfg = tiny_cfg(tmp, supervised_iters=10, mixed_iters=0, rollout_iters=0)
    train(cfg, clips=clips, text_embeddings=table, progress=False)
    onnx_path, json_path = export(tmp / "run" / "checkpoint.pt", tmp / "models")
    return tmp, onnx_path, json_path


def test_export_parity_and_ir_version(exported):
    tmp, onnx_path, json_path = exported
    proto = onnx.load(onnx_path)
    assert proto.ir_version <= 13 and proto.ir_version == IR_VERSION
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17
    meta = json.loads(json_path.read_text())
    assert meta["history"] == 20 and meta["future"] == 40 and meta["features"]["layout"] == R.LAYOUT
    assert len(meta["normalisation"]["mean"]) == R.FEATURE_DIM and len(meta["diffusion"]["alphas_cumprod"]) == 10
    assert "SYNTHETIC" in meta["training"]["data"]["note"] and meta["text_encoder"]["dim"] == 384
    from humanx.planner.export import load_checkpoint

    model, *_ = load_checkpoint(tmp / "run" / "checkpoint.pt")
    assert parity_error(model, onnx_path.read_bytes()) < 1e-4


def test_export_refuses_a_model_that_onnx_gets_wrong(monkeypatch):
    import humanx.planner.export as E

    monkeypatch.setattr(E, "parity_error", lambda model, data: 1.0)
    with pytest.raises(RuntimeError, match="differs from PyTorch"):
        to_onnx_bytes(Denoiser(TINY).eval())


def test_offline_reaction_covers_the_actor(exported, clips):
    _, onnx_path, _ = exported
    planner = Planner(onnx_path)
    clip = clips[0]
    reactor = react(planner, clip, prompt=None, stride=10)
    assert reactor.shape == (clip.frames, 22, 3) and np.all(np.isfinite(reactor))
    assert np.array_equal(reactor[:20], clip.positions[:20, REACTOR])
    assert np.abs(reactor[20:] - reactor[19]).max() > 1e-3  # it planned something, not a frozen copy
    standing = react(planner, clip, stride=25, start="standing")
    assert standing.shape == reactor.shape


def test_standing_start_is_the_default_pose_facing_the_actor(clips):
    """The reactor handed to the planner for an actor-only motion stands as the page's idle reactor does:
    arms down (not the T-pose of the rest offsets), feet on the floor, 1 m in front of the actor, facing it."""
    from humanx.planner.react import standing_reactor

    actor = clips[0].positions[:, 0]
    r = standing_reactor(actor, 5)
    assert r.shape == (5, 22, 3) and np.array_equal(r[0], r[4])
    j = {n: i for i, n in enumerate(JOINT_NAMES)}
    for side in ("left", "right"):
        assert r[0, j[f"{side}_wrist"], 1] < r[0, j[f"{side}_shoulder"], 1] - 0.3  # arms hang
    assert abs(r[0, :, 1].min() - make_skeleton(1.70).rest[:, 1].min()) < 1e-6  # feet as low as at rest
    gap = r[0, 0, [0, 2]] - actor[0, 0, [0, 2]]
    assert abs(np.linalg.norm(gap) - 1.0) < 1e-6
    to_actor = -gap / np.linalg.norm(gap)
    left_to_right = r[0, j["right_hip"], [0, 2]] - r[0, j["left_hip"], [0, 2]]
    facing = np.array([left_to_right[1], -left_to_right[0]])  # Y-up, the body's left +X at yaw 0: left→right (-1, 0) is forward (0, 1)
    assert facing @ to_actor > 0.9 * np.linalg.norm(facing)


def test_calm_measures_the_drift_of_the_replanned_reactor():
    from humanx.planner.react import calm

    class Walker:  # a planner whose every plan walks the reactor 1 cm per frame along +x
        H, F = 20, 40
        rng = None

        def plan(self, history, text):
            assert text is None and history.shape == (20, 2, 22, 3)
            step = np.zeros((40, 2, 22, 3), np.float32)
            step[..., 0] = 0.01 * np.arange(1, 41)[:, None, None]
            return history[-1][None] + step

    r = calm(Walker(), seconds=3, seeds=2, stride=10)
    assert r["drift_m"].shape == (2, 3)
    # the first planned frame is the start: 29 frames walked by the end of second 1, 89 by second 3
    assert np.allclose(r["drift_m"][:, 0], 0.29, atol=1e-4) and np.allclose(r["drift_m"][:, 2], 0.89, atol=1e-4)
    assert np.allclose(r["pelvis_m"], r["pelvis_m"][0, 0]) and np.allclose(r["wrist_m"], 0.0, atol=1e-6)
    assert np.allclose(r["turn_deg"], 0.0, atol=1e-3)

    class Turner(Walker):  # every plan turns the reactor 1 degree per frame to its left, about its pelvis
        def plan(self, history, text):
            last = history[-1].copy()
            out = np.repeat(last[None], 40, 0)
            for f in range(40):
                a = np.radians(f + 1)
                rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]], np.float32)
                out[f, REACTOR] = (last[REACTOR] - last[REACTOR, 0]) @ rot.T + last[REACTOR, 0]
            return out

    r = calm(Turner(), seconds=2, seeds=1, stride=10)
    assert np.allclose(r["turn_deg"][0], [29.0, 59.0], atol=0.05)  # + is to the left, unwrapped past 180 is not needed here


def test_calm_scene_turns_the_reactor_to_its_left_about_its_pelvis():
    from humanx.planner.react import calm_scene

    facing, turned = calm_scene(3).positions, calm_scene(3, turned=20.0).positions
    assert np.allclose(facing[:, ACTOR], turned[:, ACTOR]) and np.allclose(facing[:, REACTOR, 0], turned[:, REACTOR, 0])
    to_actor = facing[0, ACTOR, 0] - facing[0, REACTOR, 0]
    yaw = lambda pos: float(np.degrees(R.heading(torch.from_numpy(pos))))
    assert abs(yaw(facing[0, REACTOR]) - np.degrees(np.arctan2(to_actor[0], to_actor[2]))) < 1e-3
    assert abs(yaw(turned[0, REACTOR]) - yaw(facing[0, REACTOR]) - 20.0) < 1e-3  # + is the reactor's left, as turn_deg


def test_kind_weights_change_how_often_a_kind_is_drawn(clips, table):
    import dataclasses

    from humanx.data.clip import DataError
    from humanx.planner.train import Windows

    kinds = ["a" if i % 2 else "b" for i in range(len(clips))]
    mixed = [dataclasses.replace(c, kind=k) for c, k in zip(clips, kinds)]
    drawn = lambda w: [w.clips[i].kind for i in np.random.default_rng(0).choice(len(w.clips), 2000, p=w.weights)]
    even = drawn(Windows(mixed, 60, table))
    heavy = drawn(Windows(mixed, 60, table, {"a": 4.0}))
    assert 0.4 < even.count("a") / 2000 < 0.6 and heavy.count("a") / 2000 > 0.75
    assert "b" not in drawn(Windows(mixed, 60, table, {"b": 0.0}))
    with pytest.raises(DataError, match="idle"):
        Windows(mixed, 60, table, {"idle": 2.0})



def test_walking_feet_tells_a_stepping_walk_from_a_gliding_one():
    """The figure `humanx answers` prints for the handshake's walk-up: a body carried along at 1 m/s with its
    feet sliding on the floor against the same body whose ankles take turns, lifted 10 cm and planted."""
    T, v = 60, 1.0
    stand = standing_reactor(np.zeros((1, 22, 3), np.float32), 1, 0.0)[0]
    glide = np.repeat(stand[None], T, 0).astype(np.float64)
    glide[:, :, 2] += (v * np.arange(T) / 30)[:, None]
    g = walking_feet(glide)
    assert g["lift_m"] < 1e-6 and abs(g["slide_mps"] - v) < 1e-6
    step = glide.copy()
    half = 15  # frames per step: one ankle swings (lifted, moving at 2 v) while the other stays planted
    for k, ankle in enumerate((JOINT_NAMES.index("left_ankle"), JOINT_NAMES.index("right_ankle"))):
        for t in range(T):
            n, phase = divmod(t, half)
            swinging = n % 2 == k
            # the ankle's ground position: planted at the end of its last swing, swept 2 v during its own
            done = sum(1 for m in range(n) if m % 2 == k)
            z = stand[ankle, 2] + 2 * v * half / 30 * (done + (phase / half if swinging else 0))
            step[t, ankle, 2] = z
            step[t, ankle, 1] = stand[ankle, 1] + (0.1 * np.sin(np.pi * phase / half) if swinging else 0.0)
    s = walking_feet(step)
    assert s["lift_m"] > 0.09 and s["slide_mps"] < 1e-6
    assert walking_feet(np.repeat(stand[None], T, 0)) is None  # standing: not a walk


def test_mirrored_windows_swap_left_for_right_and_leave_handshakes_alone(clips, table):
    import dataclasses

    from humanx.planner.train import Windows, mirror_positions

    rest = make_skeleton(1.70).rest
    assert np.allclose(mirror_positions(rest), rest, atol=1e-9)  # the standing body is its own mirror image
    x = clips[0].positions[:60]
    assert np.allclose(mirror_positions(mirror_positions(x)), x)
    m = mirror_positions(x)
    lw, rw = JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("right_wrist")
    assert np.allclose(m[..., lw, 0], -x[..., rw, 0]) and np.allclose(m[..., lw, 1:], x[..., rw, 1:])
    yaw = lambda p: R.heading(torch.from_numpy(p[:, REACTOR]).float()).numpy()  # noqa: E731
    assert np.allclose(yaw(m), -yaw(x), atol=1e-5)  # a turn to the left becomes one to the right

    kinds = ["handshake" if i % 2 else "wave" for i in range(len(clips))]
    mixed = [dataclasses.replace(c, kind=k) for c, k in zip(clips, kinds)]
    seen = {k: [False, False] for k in ("handshake", "wave")}  # drawn as is, drawn mirrored
    w = Windows(mixed, 60, table, mirror=0.5)
    rng = np.random.default_rng(0)
    for _ in range(20):
        state = rng.bit_generator.state
        pos, _, _ = w.sample(1, rng)
        rng2 = np.random.default_rng(0)
        rng2.bit_generator.state = state
        i = rng2.choice(len(w.clips), size=1, p=w.weights)[0]
        c = w.clips[i]
        s = rng2.integers(0, c.frames - 60 + 1)
        seg = c.positions[s : s + 60]
        seen[c.kind][0] |= np.allclose(pos[0].numpy(), seg, atol=1e-6)
        seen[c.kind][1] |= np.allclose(pos[0].numpy(), mirror_positions(seg), atol=1e-6)
    assert seen["wave"] == [True, True] and seen["handshake"] == [True, False]


def test_turned_to_face_turns_the_history_off_and_the_future_to_the_actor():
    from humanx.planner.react import calm_scene
    from humanx.planner.train import turned_to_face

    yaw = lambda p: float(np.degrees(R.heading(torch.from_numpy(p))))  # noqa: E731
    seg = calm_scene(120, turned=-25.0).positions  # a reactor standing 25 degrees to the right of its partner
    out = turned_to_face(seg, 20, 10.0)
    assert np.allclose(out[:, ACTOR], seg[:, ACTOR]) and np.allclose(out[:, REACTOR, 0], seg[:, REACTOR, 0])
    assert all(abs(yaw(out[t, REACTOR]) - (-25.0 + 10.0)) < 1e-3 for t in range(20))  # the history: 10 more to the left
    to_actor = seg[19, ACTOR, 0] - seg[19, REACTOR, 0]
    face = np.degrees(np.arctan2(to_actor[0], to_actor[2]))
    assert abs(yaw(out[-1, REACTOR]) - face) < 1e-3  # and at the end it faces the actor
    turn = [yaw(out[t, REACTOR]) for t in range(19, 120)]
    assert np.all(np.diff(turn) >= -1e-6) and turn[1] - turn[0] < turn[7] - turn[6]  # one way, easing in
    bones = lambda p: np.linalg.norm(p[:, REACTOR, 1:] - p[:, REACTOR, :1], axis=-1)  # noqa: E731
    assert np.allclose(bones(out), bones(seg), atol=1e-5)  # rotated, not bent


def test_face_actor_windows_turn_only_facing_kinds(clips, table):
    import dataclasses

    from humanx.data.clip import DataError
    from humanx.planner.train import Windows

    kinds = ["idle" if i % 2 else "wave" for i in range(len(clips))]
    mixed = [dataclasses.replace(c, kind=k) for c, k in zip(clips, kinds)]
    with pytest.raises(DataError, match="history"):
        Windows(mixed, 60, table, face_actor=1.0)
    w = Windows(mixed, 60, table, face_actor=1.0, history=20)
    rng = np.random.default_rng(0)
    changed = {"idle": [], "wave": []}
    for _ in range(20):
        state = rng.bit_generator.state
        pos, _, _ = w.sample(1, rng)
        rng2 = np.random.default_rng(0)
        rng2.bit_generator.state = state
        c = w.clips[rng2.choice(len(w.clips), size=1, p=w.weights)[0]]
        s = rng2.integers(0, c.frames - 60 + 1)
        changed[c.kind].append(not np.allclose(pos[0].numpy(), c.positions[s : s + 60], atol=1e-6))
    assert changed["idle"] and all(changed["idle"]) and changed["wave"] and not any(changed["wave"])
