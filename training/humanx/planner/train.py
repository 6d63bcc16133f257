"""Scheduled training of the reaction diffusion planner (supplementary B.1, Alg. 2), top to bottom.

Each iteration draws N consecutive interaction windows per batch sample, S frames
apart (S = `stride`, the browser's re-plan stride): window i's history is the last
H frames before it, the first S of them taken from window i-1's content; its future
is the next F frames. Window 1's history is ground truth. (The paper chains whole
windows, S = F; the page keeps only S = 10 frames of each plan, and a planner trained
on whole windows drifts under that loop: still, unprompted, with a still actor,
it raised a hand and walked up to the actor after ~12 s, every seed, while at
S = F it stood for 30 s.) After the gradient step on
window i, each sample's history for window i+1 is, with probability p, built
from the model's own full DDIM sample (recovered to world, the reactor x̂ kept,
the predicted actor ŷ replaced by the real actor y^i, Alg. 2 line 23) and
otherwise from ground truth. p follows three phases: 0 (fully supervised),
rising linearly 0 -> 1 (mixed), 1 (rollout). (Alg. 2 line 19 reads
"rand() > p" for the sampled branch; with p the probability of using the
rollout history, as the text describes, the sampled branch is rand() < p.)
"""

from __future__ import annotations

import csv
import json
import random
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as Fn
from tqdm import tqdm

from ..body import JOINT_NAMES
from ..data.clip import ACTOR, FPS, REACTOR, Clip, DataError, load_clips
from . import representation as R
from .diffusion import Diffusion
from .model import Denoiser, ModelConfig


@dataclass
class TrainConfig:
    data: str = "data/procedural"  # a clip .npz or a folder of them
    out: str = "runs/planner"
    model: ModelConfig = field(default_factory=ModelConfig)
    diffusion_steps: int = 10  # T
    sampler_steps: int = 10  # DDIM steps of the full sampling loop (rollouts, export default)
    cfg_scale: float = 1.0  # classifier-free guidance scale used at inference (sidecar)
    windows: int = 3  # N consecutive windows per sample
    # every long_every-th iteration chains long_windows windows instead, drawn from the clips that are long enough
    # (e.g. 20 s idle clips): the drift of a posture over many of its own plans, which N windows never reach (0: off)
    long_windows: int = 0
    long_every: int = 2
    # the long roll-outs' clips (a .npz or folder), kept out of the ordinary windows, which would otherwise draw most of
    # their windows from them (a clip's share grows with its length); None: the clips of `data` that are long enough
    long_data: str | None = None
    stride: int = 10  # S: frames of each window's plan kept before the next (the browser's default re-plan stride)
    init: str | None = None  # an exported planner.onnx to start from (weights and normaliser), e.g. to fine-tune
    kind_weights: dict[str, float] = field(default_factory=dict)  # clip kind -> how much more often its windows are drawn
    mirror: float = 0.0  # probability that a drawn window is mirrored left for right (Windows; not HANDED_KINDS)
    face_actor: float = 0.0  # probability that a FACING_KINDS window's reactor turns to face the actor (turned_to_face)
    supervised_iters: int = 2000
    mixed_iters: int = 2000
    rollout_iters: int = 1000
    batch: int = 32
    lr: float = 5e-4
    weight_decay: float = 1e-4
    grad_clip: float = 1.0
    w_recon: float = 1.0
    w_vel: float = 1.0
    w_foot: float = 1.0
    w_inter: float = 1.0
    foot_speed: float = 0.01  # m/frame (0.3 m/s): slower GT feet count as in contact
    foot_height: float = 0.12  # m: and only when this close to the floor
    inter_radius: float = 1.0  # m: the interaction loss looks at key-joint pairs closer than this in GT
    val_fraction: float = 0.1
    val_windows: int = 128
    eval_every: int = 250
    checkpoint_every: int = 250
    norm_windows: int = 2000
    threads: int = 2
    seed: int = 0
    # Tab. 7 ablations (evaluation only, `export` refuses them): False = features in world axes instead of the
    # reactor's canonical frame; drop_features = feature groups zeroed (representation.DROPPABLE)
    canonical: bool = True
    drop_features: tuple[str, ...] = ()

    @property
    def total_iters(self) -> int:
        return self.supervised_iters + self.mixed_iters + self.rollout_iters

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        d = dict(d)
        model = ModelConfig(**d.pop("model", {}))
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown training settings: {sorted(unknown)}")
        return cls(model=model, **d)

    @classmethod
    def load(cls, path: Path) -> "TrainConfig":
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, json.JSONDecodeError, TypeError, ValueError) as e:
            raise DataError(f"{path}: not a planner config ({e})") from None


def schedule_probability(it: int, cfg: TrainConfig) -> float:
    """Probability of feeding the model's own sample back as history (Alg. 2 SCHEDULE_PROBABILITY)."""
    if it < cfg.supervised_iters:
        return 0.0
    if it < cfg.supervised_iters + cfg.mixed_iters:
        return (it - cfg.supervised_iters) / cfg.mixed_iters
    return 1.0


def phase(it: int, cfg: TrainConfig) -> str:
    if it < cfg.supervised_iters:
        return "supervised"
    return "mixed" if it < cfg.supervised_iters + cfg.mixed_iters else "rollout"


# --- data ------------------------------------------------------------------


def load_data(path: str | Path) -> list[Clip]:
    """Clips of a .npz, or of a folder's .npz files; a data set folder's test split is left out."""
    path = Path(path)
    files = sorted(f for f in path.glob("**/*.npz") if f.stem != "test") if path.is_dir() else [path]
    if not files:
        raise DataError(f"{path}: no clip .npz files found")
    clips = [c for f in files for c in load_clips(f)]
    if not clips:
        raise DataError(f"{path}: the clip archives hold no clips")
    return [c for c in clips if c.meta.get("split") != "test"]


# Kinds whose side is social convention: a handshake is right hand to right hand, so it is never mirrored.
HANDED_KINDS = frozenset({"handshake"})
# joint i of a mirrored pose is joint MIRROR[i] of the pose, its x negated (left_* <-> right_*)
MIRROR = np.array([JOINT_NAMES.index(n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")) for n in JOINT_NAMES])


def mirror_positions(pos: np.ndarray) -> np.ndarray:
    """(..., 22, 3) world positions -> the same motion mirrored in the x = 0 plane, left and right swapped."""
    out = pos[..., MIRROR, :].copy()
    out[..., 0] *= -1
    return out


# Kinds whose reactor stands and attends to the actor. Their clips keep the reactor's start heading, up to 27 degrees
# off the actor (generator 1.1, 90th percentile), so nothing in the data turns a reactor back to its partner, and
# re-planned on its own plans the reactor's heading wandered off without return (docs/planner/README.md).
FACING_KINDS = frozenset({"idle", "talk"})
FACE_OFF_DEG = 30.0  # the history is turned up to this far off the clip's own heading, either side
FACE_TURN_DEG_S = 45.0  # and the reactor turns to face the actor at this rate (not faster than in half a second)


def turned_to_face(seg: np.ndarray, history: int, off_deg: float) -> np.ndarray:
    """(L, 2, 22, 3) world positions -> the reactor turned about its own pelvis `off_deg` (+ left) away from its
    heading through the first `history` frames, then turning (smoothstep) until it faces the actor's pelvis at
    the last history frame, and facing it from then on. The pelvis path and the actor are the segment's own."""
    hist = torch.from_numpy(seg[history - 1])
    to_actor = (hist[ACTOR, 0] - hist[REACTOR, 0]).numpy()
    face = float(np.arctan2(to_actor[0], to_actor[2]))
    own = float(R.heading(hist[REACTOR]))
    start = np.radians(off_deg)
    end = float(np.angle(np.exp(1j * (face - own))))  # the rotation that makes the reactor face the actor
    turn_frames = max(FPS / 2, abs(np.degrees(end - start)) / FACE_TURN_DEG_S * FPS)
    u = np.clip((np.arange(len(seg)) - (history - 1)) / turn_frames, 0.0, 1.0)
    angle = start + (end - start) * (3 * u**2 - 2 * u**3)
    out = seg.copy()
    pelvis = seg[:, REACTOR, :1]
    out[:, REACTOR] = R.rotate_y(torch.from_numpy(seg[:, REACTOR] - pelvis), torch.from_numpy(angle[:, None])).numpy() + pelvis
    return out


class Windows:
    """Samples segments of `length` consecutive frames (H history + the windows' futures), one prompt each;
    `kind_weights` draws the windows of some clip kinds more (or less) often than their share of frames; `mirror`:
    the probability that a segment (both people) is mirrored left for right (a planner trained with 0.5 still turns
    its idle reactor one way on its own plans, as the unmirrored shipped one does: docs/planner/README.md);
    `face_actor`: the probability that a FACING_KINDS segment is `turned_to_face` after its first `history` frames."""

    def __init__(self, clips: list[Clip], length: int, text_table: dict[str, np.ndarray], kind_weights: dict | None = None,
                 mirror: float = 0.0, face_actor: float = 0.0, history: int = 0):
        kind_weights = kind_weights or {}
        unknown = set(kind_weights) - {c.kind for c in clips}
        if unknown:
            raise DataError(f"kind_weights names kinds the data lacks: {sorted(unknown)}")
        self.clips = [c for c in clips if c.frames >= length]
        if not self.clips:
            raise DataError(f"no clip is at least {length} frames ({length / FPS:.1f} s) long")
        self.length, self.text_table, self.mirror = length, text_table, mirror
        if face_actor and not 0 < history < length:
            raise DataError(f"face_actor needs the history length (0 < history < {length}), not {history}")
        self.face_actor, self.history = face_actor, history
        w = np.array([(c.frames - length + 1) * kind_weights.get(c.kind, 1.0) for c in self.clips], np.float64)
        self.weights = w / w.sum()

    def sample(self, n: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """-> world positions (n, L, 2, 22, 3), text embeddings (n, 384), text mask (n,)."""
        idx = rng.choice(len(self.clips), size=n, p=self.weights)
        pos, text, mask = [], [], []
        for i in idx:
            c = self.clips[i]
            s = rng.integers(0, c.frames - self.length + 1)
            seg = c.positions[s : s + self.length]
            if self.mirror and c.kind not in HANDED_KINDS and rng.random() < self.mirror:
                seg = mirror_positions(seg)
            if self.face_actor and c.kind in FACING_KINDS and rng.random() < self.face_actor:
                seg = turned_to_face(seg, self.history, rng.uniform(-FACE_OFF_DEG, FACE_OFF_DEG))
            pos.append(seg)
            if c.texts:
                text.append(self.text_table[c.texts[rng.integers(len(c.texts))]])
                mask.append(1.0)
            else:
                text.append(np.zeros(384, np.float32))
                mask.append(0.0)
        return torch.from_numpy(np.stack(pos)).float(), torch.from_numpy(np.stack(text)), torch.tensor(mask)


def split_clips(clips: list[Clip], val_fraction: float) -> tuple[list[Clip], list[Clip]]:
    """The data set's own train/val split when clips carry one; else every k-th clip is validation."""
    if any(c.meta.get("split") == "val" for c in clips):
        return [c for c in clips if c.meta.get("split") == "train"], [c for c in clips if c.meta.get("split") == "val"]
    k = max(2, round(1 / val_fraction)) if val_fraction > 0 else len(clips) + 1
    val = [c for i, c in enumerate(clips) if i % k == k - 1]
    train = [c for i, c in enumerate(clips) if i % k != k - 1]
    return train, (val or train[:1])


def text_table(clips: list[Clip]) -> dict[str, np.ndarray]:
    from .text import embed

    texts = sorted({t for c in clips for t in c.texts})
    return dict(zip(texts, embed(texts)))


# --- one window: features, loss ---------------------------------------------


def frame_transform(reactor_pose: torch.Tensor, canonical: bool = True) -> torch.Tensor:
    """The window's transform: the reactor's canonical frame, or (ablation) the world frame itself."""
    tf = R.canonical_transform(reactor_pose)
    return tf if canonical else torch.zeros_like(tf)


def window_features(hist_world: torch.Tensor, fut_world: torch.Tensor, norm: R.Normalizer, canonical: bool = True,
                    drop=()):
    """Canonicalise history+future at the reactor's last history frame; normalised (history, future, tf)."""
    tf = frame_transform(hist_world[:, -1, REACTOR], canonical)
    z = norm(R.encode(torch.cat([hist_world, fut_world], 1), tf, drop))
    H = hist_world.shape[1]
    return z[:, :H], z[:, H:], tf


def losses(pred: torch.Tensor, target: torch.Tensor, history: torch.Tensor, norm: R.Normalizer, cfg: TrainConfig):
    """Reconstruction (normalised features), velocity, foot contact and interaction (distance map) losses."""
    recon = Fn.mse_loss(pred, target)
    # positions in metres, canonical frame; the last history frame anchors the first future velocity
    last = norm.inverse(history[:, -1:])
    p = R.canonical_positions(norm.inverse(torch.cat([last, pred], 1)))
    g = R.canonical_positions(norm.inverse(torch.cat([last, target], 1)))
    vp, vg = p[:, 1:] - p[:, :-1], g[:, 1:] - g[:, :-1]
    vel = Fn.mse_loss(vp, vg) * FPS**2  # (m/s)^2
    feet_g = g[:, 1:, :, R.FEET]
    contact = (vg[:, :, :, R.FEET].norm(dim=-1) < cfg.foot_speed) & (feet_g[..., 1] < cfg.foot_height)
    foot = (vp[:, :, :, R.FEET].norm(dim=-1) ** 2 * contact).sum() / contact.sum().clamp_min(1) * FPS**2
    kp = p[:, 1:, :, R.FIELD_JOINTS]
    kg = g[:, 1:, :, R.FIELD_JOINTS]
    dp = torch.cdist(kp[:, :, ACTOR], kp[:, :, REACTOR])
    dg = torch.cdist(kg[:, :, ACTOR], kg[:, :, REACTOR])
    near = (dg < cfg.inter_radius).float()
    inter = ((dp - dg) ** 2 * near).sum() / near.sum().clamp_min(1)
    total = cfg.w_recon * recon + cfg.w_vel * vel + cfg.w_foot * foot + cfg.w_inter * inter
    return total, {"recon": recon.item(), "vel": vel.item(), "foot": foot.item(), "inter": inter.item()}


def guided(model: Denoiser, history, text, text_mask, cfg_scale: float):
    """denoise(x_t, t) for the sampler; cfg_scale != 1 runs conditioned and null prompts as one batch of 2B."""

    def denoise(x_t, t):
        if cfg_scale == 1.0:
            return model(x_t, history, t.float(), text, text_mask)
        both = model(
            torch.cat([x_t, x_t]), torch.cat([history, history]), torch.cat([t, t]).float(),
            torch.cat([text, text]), torch.cat([text_mask, torch.zeros_like(text_mask)]),
        )
        cond, uncond = both.chunk(2)
        return uncond + cfg_scale * (cond - uncond)

    return denoise


@torch.no_grad()
def sample_plan(model, diffusion, history, text, text_mask, steps, cfg_scale=1.0, generator=None):
    """The full sampling loop from noise (what the browser runs): normalised future (B, F, D)."""
    was_training = model.training
    model.eval()
    shape = (history.shape[0], model.cfg.future, history.shape[2])
    x_T = torch.randn(shape, generator=generator)
    out = diffusion.ddim_sample(guided(model, history, text, text_mask, cfg_scale), x_T, steps)
    model.train(was_training)
    return out


# --- the trainer --------------------------------------------------------------


class Trainer:
    def __init__(self, cfg: TrainConfig, clips: list[Clip] | None = None, text_embeddings: dict | None = None):
        self.cfg = cfg
        torch.set_num_threads(cfg.threads)
        random.seed(cfg.seed)
        np.random.seed(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)  # noise of rollouts
        clips = clips if clips is not None else load_data(cfg.data)
        train, val = split_clips(clips, cfg.val_fraction)
        long_clips = load_data(cfg.long_data) if cfg.long_windows and cfg.long_data else None
        table = text_embeddings if text_embeddings is not None else text_table(clips + (long_clips or []))
        H, F = cfg.model.history, cfg.model.future
        if not 1 <= cfg.stride <= F:
            raise DataError(f"stride {cfg.stride} must be in 1..{F} (the planned frames)")
        def chained(n: int, source: list[Clip], kind_weights: dict) -> Windows:  # segments for n windows S frames apart
            return Windows(source, H + (n - 1) * cfg.stride + F, table, kind_weights, cfg.mirror, cfg.face_actor, H)

        self.train_windows = chained(cfg.windows, train, cfg.kind_weights)
        self.long_windows = None
        if cfg.long_windows:
            if cfg.long_every < 1:
                raise DataError(f"long_every {cfg.long_every} must be at least 1")
            # long_data's clips are drawn by length alone: kind_weights are the ordinary windows'
            self.long_windows = (chained(cfg.long_windows, train, cfg.kind_weights) if long_clips is None
                                 else chained(cfg.long_windows, long_clips, {}))
        self.val_windows = Windows(val, H + F, table)
        self.diffusion = Diffusion(cfg.diffusion_steps)
        self.model = Denoiser(cfg.model)
        if cfg.init:
            from .export import import_onnx

            state, mc, self.norm = import_onnx(Path(cfg.init))
            if mc != cfg.model:
                raise DataError(f"{cfg.init}: its network {mc.to_dict()} is not the config's {cfg.model.to_dict()}")
            self.model.load_state_dict(state)
        else:
            self.norm = self._fit_normalizer()
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.iteration = 0
        self.val_batch = self._fixed_val_batch()
        self.data_description = {
            "source": sorted({c.source for c in clips}),
            "clips": len(clips), "train_clips": len(train), "val_clips": len(val),
            "hours": round(sum(c.frames for c in clips) / FPS / 3600, 3),
            "kinds": sorted({c.kind for c in clips}),
            **({"long_clips": len(long_clips)} if long_clips is not None else {}),
        }
        if cfg.init:  # the file may be overwritten by this run's own export: name its content
            import hashlib

            self.data_description["init_sha256"] = hashlib.sha256(Path(cfg.init).read_bytes()).hexdigest()
        info = Path(cfg.data) / "info.json"
        if info.exists():  # the procedural generator's own description of the set
            meta = json.loads(info.read_text())
            self.data_description.update({k: meta[k] for k in ("what", "generator_version", "seed") if k in meta})

    def _fit_normalizer(self) -> R.Normalizer:
        rng = np.random.default_rng(self.cfg.seed + 1)
        H = self.cfg.model.history
        w, _, _ = self.train_windows.sample(self.cfg.norm_windows, rng)
        w = w[:, : H + self.cfg.model.future]
        return R.Normalizer.fit(R.encode(w, frame_transform(w[:, H - 1, REACTOR], self.cfg.canonical), self.cfg.drop_features))

    def _fixed_val_batch(self):
        rng = np.random.default_rng(self.cfg.seed + 2)
        w, text, mask = self.val_windows.sample(self.cfg.val_windows, rng)
        H = self.cfg.model.history
        h, f, tf = window_features(w[:, :H], w[:, H:], self.norm, self.cfg.canonical, self.cfg.drop_features)
        g = torch.Generator().manual_seed(self.cfg.seed + 3)
        t = torch.randint(0, self.diffusion.T, (len(w),), generator=g)
        noise = torch.randn(f.shape, generator=g)
        return {"world": w, "h": h, "f": f, "tf": tf, "text": text, "mask": mask, "t": t, "noise": noise}

    def train_iteration(self) -> dict:
        """One iteration of Alg. 2 over N windows. Returns the mean losses and the world histories used."""
        cfg, H, F = self.cfg, self.cfg.model.history, self.cfg.model.future
        self.model.train()
        long = self.long_windows is not None and self.iteration % cfg.long_every == cfg.long_every - 1
        N = cfg.long_windows if long else cfg.windows
        seg, text, mask = (self.long_windows if long else self.train_windows).sample(cfg.batch, self.rng)
        p = schedule_probability(self.iteration, cfg)
        hist_world = seg[:, :H]  # Z <- {x^0, y^0}
        histories, logs = [], []
        S = cfg.stride
        for i in range(1, N + 1):
            histories.append(hist_world)
            fut_world = seg[:, H + (i - 1) * S : H + (i - 1) * S + F]
            h, z0, tf = window_features(hist_world, fut_world, self.norm, cfg.canonical, cfg.drop_features)
            t = torch.randint(0, self.diffusion.T, (cfg.batch,))
            z_t = self.diffusion.q_sample(z0, t, torch.randn_like(z0))
            z0_hat = self.model(z_t, h, t.float(), text, mask)
            loss, parts = losses(z0_hat, z0, h, self.norm, cfg)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
            self.opt.step()
            logs.append({"loss": loss.item(), **parts})
            if i == N:
                break
            content = fut_world[:, :S].clone()  # window i's first S frames: GT unless its sample is fed back
            use = torch.from_numpy(self.rng.random(cfg.batch) < p)
            if use.any():
                plan = sample_plan(self.model, self.diffusion, h[use], text[use], mask[use], cfg.sampler_steps, generator=self.gen)
                world = R.recover(self.norm.inverse(plan), tf[use])[:, :S]
                world[:, :, ACTOR] = fut_world[use][:, :S, ACTOR]  # ŷ -> real actor y^i
                content[use] = world
            hist_world = torch.cat([hist_world, content], 1)[:, -H:]
        self.iteration += 1
        out = {k: float(np.mean([l[k] for l in logs])) for k in logs[0]}
        return {**out, "p": p, "histories": histories}

    @torch.no_grad()
    def validate(self) -> dict:
        """Fixed validation windows with GT history: denoising losses at fixed t/noise, and the
        full sampled plan's reactor error (MPJPE, metres) against GT."""
        self.model.eval()
        v = self.val_batch
        z_t = self.diffusion.q_sample(v["f"], v["t"], v["noise"])
        pred = self.model(z_t, v["h"], v["t"].float(), v["text"], v["mask"])
        loss, parts = losses(pred, v["f"], v["h"], self.norm, self.cfg)
        plan = sample_plan(self.model, self.diffusion, v["h"], v["text"], v["mask"], self.cfg.sampler_steps,
                           generator=torch.Generator().manual_seed(self.cfg.seed + 4))
        world = R.recover(self.norm.inverse(plan), v["tf"])
        gt = v["world"][:, self.cfg.model.history :]
        err = (world - gt).norm(dim=-1)
        self.model.train()
        return {"val_loss": loss.item(), **{f"val_{k}": x for k, x in parts.items()},
                "val_mpjpe_reactor": err[:, :, REACTOR].mean().item(),
                "val_mpjpe_actor": err[:, :, ACTOR].mean().item()}

    # --- checkpoints ---

    def state(self) -> dict:
        return {
            "config": self.cfg.to_dict(), "model": self.model.state_dict(), "optimizer": self.opt.state_dict(),
            "iteration": self.iteration, "norm": self.norm.state_dict(), "data": self.data_description,
            "rng": {"numpy": self.rng.bit_generator.state, "torch": torch.get_rng_state(),
                    "gen": self.gen.get_state(), "python": random.getstate()},
        }

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(".tmp")
        torch.save(self.state(), tmp)
        tmp.replace(path)  # a kill mid-write never leaves a broken checkpoint

    def load(self, path: Path) -> None:
        s = torch.load(path, weights_only=False)
        self.model.load_state_dict(s["model"])
        self.opt.load_state_dict(s["optimizer"])
        self.iteration = s["iteration"]
        self.norm = R.Normalizer(s["norm"]["mean"], s["norm"]["std"])
        self.val_batch = self._fixed_val_batch()
        self.rng.bit_generator.state = s["rng"]["numpy"]
        torch.set_rng_state(s["rng"]["torch"])
        self.gen.set_state(s["rng"]["gen"])
        random.setstate(s["rng"]["python"])


LOG_FIELDS = ["iteration", "phase", "p", "loss", "recon", "vel", "foot", "inter", "it_per_s",
              "val_loss", "val_recon", "val_vel", "val_foot", "val_inter", "val_mpjpe_reactor", "val_mpjpe_actor"]


def train(cfg: TrainConfig, resume: bool = False, clips: list[Clip] | None = None, text_embeddings=None,
          progress: bool = True, stop_at: int | None = None) -> Path:
    """Run (or resume) training into cfg.out: config.json, checkpoint.pt, log.csv.
    stop_at ends the run early at that iteration, as an interruption would (tests)."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "checkpoint.pt"
    trainer = Trainer(cfg, clips, text_embeddings)
    if resume:
        if not ckpt.exists():
            raise DataError(f"{ckpt}: no checkpoint to resume from")
        trainer.load(ckpt)
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    log_path = out / "log.csv"
    new_log = not (resume and log_path.exists())
    with open(log_path, "w" if new_log else "a", newline="") as fh:
        log = csv.DictWriter(fh, LOG_FIELDS, extrasaction="ignore")
        if new_log:
            log.writeheader()
        bar = tqdm(total=cfg.total_iters, initial=trainer.iteration, desc="planner", disable=not progress)
        t0, n0 = time.perf_counter(), trainer.iteration
        try:
            while trainer.iteration < min(cfg.total_iters, stop_at or cfg.total_iters):
                it = trainer.iteration
                row = trainer.train_iteration()
                row.update(iteration=it, phase=phase(it, cfg), it_per_s=(trainer.iteration - n0) / (time.perf_counter() - t0))
                last = trainer.iteration == cfg.total_iters
                if trainer.iteration % cfg.eval_every == 0 or last:
                    row.update(trainer.validate())
                    bar.set_postfix(loss=f"{row['loss']:.3f}", val=f"{row['val_loss']:.3f}", p=f"{row['p']:.2f}")
                log.writerow(row)
                if trainer.iteration % cfg.checkpoint_every == 0:
                    fh.flush()
                    trainer.save(ckpt)
                bar.update(1)
        finally:
            trainer.save(ckpt)
            bar.close()
    return out


def plot_curves(log_path: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(log_path)))
    it = np.array([int(r["iteration"]) for r in rows])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for k in ("loss", "recon", "vel", "foot", "inter"):
        axes[0].plot(it, [float(r[k]) for r in rows], label=k, lw=0.7)
    axes[0].set_yscale("log"), axes[0].set_title("training losses"), axes[0].legend()
    ev = [r for r in rows if r["val_loss"]]
    ei = [int(r["iteration"]) for r in ev]
    for k in ("val_loss", "val_recon", "val_vel", "val_inter"):
        axes[1].plot(ei, [float(r[k]) for r in ev], "o-", label=k, ms=3)
    axes[1].set_yscale("log"), axes[1].set_title("validation (GT history, fixed t)"), axes[1].legend()
    for k in ("val_mpjpe_reactor", "val_mpjpe_actor"):
        axes[2].plot(ei, [float(r[k]) for r in ev], "o-", label=k, ms=3)
    axes[2].set_title("validation: full sampled plan MPJPE (m)"), axes[2].legend()
    for a in axes:
        a.set_xlabel("iteration")
        for x, name in _phase_edges(rows):
            a.axvline(x, color="gray", ls="--", lw=0.7)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    plt.close(fig)


def _phase_edges(rows):
    edges, prev = [], None
    for r in rows:
        if r["phase"] != prev and prev is not None:
            edges.append((int(r["iteration"]), r["phase"]))
        prev = r["phase"]
    return edges
