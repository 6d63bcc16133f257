"""`humanx train-policy`: the actor-aware tracking policy (supplementary B.2), top to bottom.

One run = PPO (rsl-rl, `ppo.Trainer`) + the AMP discriminator on `TrackingEnv`
over reference clips of the procedural data set, under a curriculum:

- root assist starts at `assist_start` and drops by `assist_step` whenever the
  success rate (episodes ending without a fall or a lost root, over the last
  `success_window` iterations) passes `success_threshold`, at most once per
  `patience` iterations; a deadline caps it, falling linearly from
  `assist_start` at `deadline_from` x iterations to 0 at `assist_zero_by` x
  iterations: the end of every run trains without help, whatever the success
  rate did, and the shipped policy is that run's;
- capture noise on y_real and the share of mismatched-actor episodes ramp in
  with the same progress (1 - assist / assist_start), to `noise_final` and
  `mismatch_final`: tracking is learnt first, robustness to the capture after.

Before PPO, a run may distill the balance teacher (teacher.py, distill.py) into the
policy network (`distill`, empty: no distillation): PPO then starts from a policy
that already stands, steps and gestures without assist instead of from the PD
tracker, and `critic_warmup` iterations train only the value function first, so
the first advantages do not undo what was distilled.

Everything a run needs is in one config JSON (configs/cpu.json, configs/gpu.json).
The run folder holds config.json, checkpoint.pt (resumable: `--resume`), log.csv
(one row per iteration), curves.png, and at the end policy.onnx + policy.json
(export.py, checked against PyTorch). Resuming restarts the episodes (MuJoCo
states are not saved) but keeps networks, optimisers, discriminator,
normalisers, curriculum and random generators.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import mujoco
import numpy as np
import torch
from tqdm import tqdm

from ..cli import MODELS_DIR
from ..data.clip import ARRAYS, FPS, Clip, DataError, load_clips
from .distill import DistillConfig, distill
from .env import EnvConfig, TrackingEnv
from .export import actor_from_onnx, export_policy, split_member
from .ppo import PPOConfig, Trainer
from ..planner.react import Planner, react
from .reference import ReferenceSet, build_reference_set, synthetic_clips
from .rollouts import reference_clip
from .spec import REF_OFFSETS, PolicySpec, load_spec
from .streams import StreamError, stream_pieces

CONFIGS = Path(__file__).parent / "configs"
TASK = "tracking of procedural reference clips (SYNTHETIC data): balance teacher distilled, then PPO + AMP"
CURRICULUM_OWNED = ("assist", "actor_noise", "mismatch_prob", "num_envs", "seed")  # EnvConfig fields set here


@dataclass
class Curriculum:
    assist_start: float = 1.0
    assist_step: float = 0.1
    success_threshold: float = 0.9
    success_window: int = 10  # iterations whose episodes make up the success rate
    patience: int = 20  # at least this many iterations between two assist drops
    deadline_from: float = 0.5  # fraction of the run from which the deadline starts to bind
    assist_zero_by: float = 0.8  # fraction of the run from which the assist is 0 regardless
    noise_final: float = 0.015  # m, capture-noise std at assist 0
    mismatch_final: float = 0.15  # share of mismatched-actor episodes at assist 0


@dataclass
class PolicyTrainConfig:
    data: str = "data/procedural/train.npz"  # clip archive with joint angles
    max_clips: int = 0  # first N clips (0: all)
    # Long synthetic references of a reactor standing in the default pose (half of them swaying a
    # little) in front of a gesturing actor: the page's idle reference, held for longer than any clip.
    standing_clips: int = 0
    standing_frames: int = 600
    # Every reference clip continues this many frames in its last pose (both people still): the
    # page's reactor stands in planned poses for long stretches, which the clips (<= 8 s, mostly
    # moving) barely show; measured: without it the distilled policy held a planned standing pose
    # for 6.7 s where the teacher held it for 26 s and more.
    hold_end: int = 0
    # More clip archives appended to the references from iteration `extra_data_from` on, e.g. planner
    # roll-outs (`humanx policy-rollouts`): data-set references first, then roll-outs (B.2).
    extra_data: list = field(default_factory=list)
    extra_data_from: int = 0
    # Reference streams recorded in the page (bench/record-stream.mjs), cut into pieces of `stream_piece` frames,
    # each piece there `stream_copies` times (episodes draw clips uniformly): the page's plans beside the data set's.
    page_streams: list = field(default_factory=list)
    stream_piece: int = 240
    stream_copies: int = 1
    # s: each stream only up to this long before its first stand-up (null: all of it). After a fall the plans chase
    # the falling body, beyond even the look-ahead teacher.
    stream_until_standup: float | None = None
    # Clips of these kinds (Clip.kind) among the references this many times in all (episodes draw clips uniformly):
    # hard negatives by kind, as PHC mines them by clip. The students fail where the reactor walks up to the actor
    # and stops (beckon, handshake, high five, hug), and that is the page's first fall too.
    kind_copies: dict = field(default_factory=dict)
    # Make-way clips (scripts/walk-in-clips.py: an actor walks at the reactor, who steps out of its way), each among
    # the references `make_way_copies` times: tracked as recorded, observed as `make_way_planner` plans for their
    # actor with no prompt (ReferenceSet.observed). The page's plan barely moves when the actor walks in
    # (docs/planner/README.md), so the policy has to make way on the actor's approach alone.
    make_way_data: str = ""
    make_way_planner: str = ""  # a planner.onnx ("": the shipped one)
    make_way_copies: int = 1
    # only the make-way clips whose reactor makes way so (meta "variant": "aside", "back"; []: all). The student sees
    # the same still plan and approaching actor in all of them: taught to step left, right or back alike, its mean
    # action steps nowhere, while "back" (straight away from the actor) follows from what it sees.
    make_way_variants: list = field(default_factory=list)
    # s before and after each make-way clip's cue (meta "cue_frame": the actor sets off) that are kept ([]: all of it).
    # Their episodes begin at or before the cue (ReferenceSet.begin_within): whole clips stand still for 2-9 s first.
    make_way_around: list = field(default_factory=list)
    out: str = "runs/policy/cpu"
    models: str = ""  # folder with humanoid.xml + skeleton.json ("": public/models)
    iterations: int = 1000
    num_envs: int = 64
    threads: int = 1  # torch intra-op threads (the env is physics-bound; 1 is fastest on a shared box)
    checkpoint_every: int = 25
    seed: int = 0
    distill: dict = field(default_factory=dict)  # DistillConfig fields; empty: PPO starts from the PD tracker
    # A checkpoint.pt whose actor and critic (observation normalisers included) a new run starts from, e.g. a student
    # of the balance teacher that DAgger rounds with the look-ahead teacher go on from ("": fresh networks).
    init: str = ""
    # Control steps ahead at which the policy observes the reactor's reference (spec.REF_OFFSETS if empty). An init
    # checkpoint that observed fewer starts with zero weights on the new ones, so it acts as before.
    ref_offsets: list = field(default_factory=list)
    # The reference leash (PolicySpec.ref_leash, m, and its return speed, m/s) in training too: the policy observes
    # the leashed reference and the teachers aim at it, so a student is not taught to step back to a plan that the
    # page's policy, leashed, no longer sees. The export's sidecar carries it (0: off, the reference itself).
    ref_leash: float = 0.0
    ref_leash_return: float = 0.0
    ref_leash_anchor: list = field(default_factory=lambda: ["pelvis"])  # PolicySpec.ref_leash_anchor
    actor_reach: float = 0.0  # PolicySpec.actor_reach, m (0: off), as ref_leash: observed in training, in the sidecar
    critic_warmup: int = 0  # first PPO iterations that train the critic only (the actor frozen)
    ppo: dict = field(default_factory=dict)  # PPOConfig fields
    env: dict = field(default_factory=dict)  # EnvConfig fields other than CURRICULUM_OWNED
    curriculum: dict = field(default_factory=dict)  # Curriculum fields

    def ppo_config(self) -> PPOConfig:
        return PPOConfig(**{**self.ppo, "seed": self.seed, "hidden": tuple(self.ppo.get("hidden", PPOConfig.hidden))})

    def env_config(self) -> EnvConfig:
        return EnvConfig(**self.env, num_envs=self.num_envs, seed=self.seed)

    def policy_spec(self) -> PolicySpec:
        xml = Path(self.models or MODELS_DIR) / "humanoid.xml"
        offsets = {"ref_offsets": tuple(self.ref_offsets)} if self.ref_offsets else {}
        return load_spec(xml, ref_leash=self.ref_leash, ref_leash_return=self.ref_leash_return,
                         ref_leash_anchor=tuple(self.ref_leash_anchor), actor_reach=self.actor_reach, **offsets)

    def curriculum_config(self) -> Curriculum:
        return Curriculum(**self.curriculum)

    def distill_config(self) -> DistillConfig | None:
        return DistillConfig(**self.distill) if self.distill else None

    @classmethod
    def load(cls, path: Path) -> "PolicyTrainConfig":
        try:
            d = json.loads(Path(path).read_text())
            unknown = set(d) - {f.name for f in fields(cls)}
            if unknown:
                raise ValueError(f"unknown settings {sorted(unknown)}")
            cfg = cls(**d)
            owned = set(cfg.env) & set(CURRICULUM_OWNED)
            if owned:
                raise ValueError(f"env settings {sorted(owned)} are set by the run/curriculum, not the env block")
            cfg.ppo_config(), cfg.env_config(), cfg.curriculum_config(), cfg.distill_config()  # reject unknown nested keys now
            if cfg.ref_offsets or cfg.ref_leash or cfg.ref_leash_return or cfg.actor_reach or cfg.ref_leash_anchor != ["pelvis"]:
                cfg.policy_spec()  # reject bad offsets, leashes and reaches now
            return cfg
        except (OSError, json.JSONDecodeError, TypeError, ValueError) as e:
            raise DataError(f"{path}: not a policy training config ({e})") from None


# --- the curriculum ---------------------------------------------------------


class Schedule:
    """Assist level from the success rate, under the deadline; noise and mismatch follow the progress."""

    def __init__(self, c: Curriculum, iterations: int) -> None:
        self.c, self.iterations = c, iterations
        self.level = c.assist_start
        self.since_change = 0
        self.outcomes: list[tuple[int, int]] = []  # (terminated, completed) per iteration

    def success_rate(self) -> float:
        t, c = np.sum(self.outcomes[-self.c.success_window :], axis=0) if self.outcomes else (0, 0)
        return float(c / (t + c)) if t + c else 0.0

    def deadline(self, it: int) -> float:
        start, zero = self.c.deadline_from * self.iterations, self.c.assist_zero_by * self.iterations
        if it >= zero:
            return 0.0
        return self.c.assist_start * min(1.0, (zero - it) / (zero - start)) if zero > start else self.c.assist_start

    def update(self, it: int, terminated: int, completed: int) -> None:
        """After iteration `it`: record its episodes; maybe lower the assist for iteration it + 1."""
        self.outcomes.append((terminated, completed))
        self.since_change += 1
        ready = self.since_change >= self.c.patience and len(self.outcomes) >= self.c.success_window
        if ready and self.level > 0 and self.success_rate() >= self.c.success_threshold:
            self.level, self.since_change = max(0.0, self.level - self.c.assist_step), 0
        self.level = min(self.level, self.deadline(it + 1))

    def apply(self, env: EnvConfig) -> None:
        progress = 1.0 - self.level / self.c.assist_start if self.c.assist_start > 0 else 1.0
        env.assist = self.level
        env.actor_noise = progress * self.c.noise_final
        env.mismatch_prob = progress * self.c.mismatch_final

    def state(self) -> dict:
        return {"level": self.level, "since_change": self.since_change, "outcomes": self.outcomes}

    def load(self, s: dict) -> None:
        self.level, self.since_change = s["level"], s["since_change"]
        self.outcomes = [tuple(o) for o in s["outcomes"]]


# --- data ---------------------------------------------------------------------


def load_reference_clips(cfg: PolicyTrainConfig, extra: bool = False) -> list[Clip]:
    clips = load_clips(Path(cfg.data))
    clips = clips[: cfg.max_clips] if cfg.max_clips else clips
    for path in cfg.extra_data if extra else []:
        clips = clips + load_clips(Path(path))
    clips = [hold_last_pose(c, cfg.hold_end) for c in clips] if cfg.hold_end else clips
    clips = clips + [c for c in clips for _ in range(int(cfg.kind_copies.get(c.kind, 1)) - 1)]
    half = cfg.standing_clips // 2
    clips = clips + synthetic_clips(half, cfg.standing_frames, seed=cfg.seed, motion=0.0) + synthetic_clips(
        cfg.standing_clips - half, cfg.standing_frames, seed=cfg.seed + 1, motion=0.3)
    if not clips:
        raise DataError(f"{cfg.data}: no clips")
    if any(c.angles is None for c in clips):
        raise DataError(f"{cfg.data}: clips without joint angles cannot be tracking references")
    return clips


def load_reference_set(cfg: PolicyTrainConfig, spec: PolicySpec, extra: bool = False) -> ReferenceSet:
    """The training references: load_reference_clips' clips, then the page streams' pieces."""
    model = mujoco.MjModel.from_xml_path(spec.xml_path)
    clips = load_reference_clips(cfg, extra)
    qpos: list = [None] * len(clips)
    observed: list = [None] * len(clips)
    within: list = [None] * len(clips)
    if cfg.make_way_data:
        way, plans = make_way_clips(cfg)
        k = cfg.make_way_copies
        clips, qpos, observed = clips + way * k, qpos + [None] * len(way) * k, observed + plans * k
        within += [int(c.meta["cue_frame"]) + 1 if "cue_frame" in c.meta else None for c in way] * k
    if cfg.page_streams:
        try:
            pieces, piece_qpos = stream_pieces(cfg.page_streams, model, spec.fps, cfg.stream_piece,
                                                       cfg.stream_until_standup)
        except StreamError as e:
            raise DataError(str(e)) from None
        clips, qpos = clips + pieces * cfg.stream_copies, qpos + piece_qpos * cfg.stream_copies
        observed += [None] * (len(clips) - len(observed))
        within += [None] * (len(clips) - len(within))
    return build_reference_set(model, spec, clips, qpos, observed, within)


def make_way_clips(cfg: PolicyTrainConfig) -> tuple[list[Clip], list[Clip]]:
    """The make-way clips (held `hold_end` frames at the end, as the others) and, for each, a clip whose reactor is
    the planner's reaction to its actor with no prompt."""
    clips = load_clips(Path(cfg.make_way_data))
    if cfg.make_way_variants:
        clips = [c for c in clips if c.meta.get("variant") in cfg.make_way_variants]
        if not clips:
            raise DataError(f"{cfg.make_way_data}: no make-way clips of the variants {cfg.make_way_variants}")
    if cfg.make_way_around:
        clips = [around_cue(c, *cfg.make_way_around) for c in clips]
    clips = [hold_last_pose(c, cfg.hold_end) for c in clips] if cfg.hold_end else clips
    if any(c.angles is None for c in clips):
        raise DataError(f"{cfg.make_way_data}: clips without joint angles cannot be tracking references")
    planner = Planner(Path(cfg.make_way_planner or MODELS_DIR / "planner.onnx"), seed=cfg.seed)
    plans = [reference_clip(c, react(planner, c), None, "make-way plan")[0]
             for c in tqdm(clips, desc="make-way plans", disable=None)]
    return clips, plans


def around_cue(clip: Clip, before: float, after: float) -> Clip:
    """The clip's frames from `before` s before its cue (meta "cue_frame") to `after` s after it."""
    if "cue_frame" not in clip.meta:
        raise DataError(f"a make-way clip ({clip.kind}) has no cue_frame to cut around")
    cue = int(clip.meta["cue_frame"])
    rows = slice(max(0, cue - round(before * FPS)), min(clip.frames, cue + round(after * FPS) + 1))
    cut = {k: v[rows] for k in ARRAYS if (v := getattr(clip, k)) is not None}
    return dataclasses.replace(clip, **cut, meta={**clip.meta, "cue_frame": cue - rows.start})


def hold_last_pose(clip: Clip, frames: int) -> Clip:
    """The clip followed by `frames` copies of its last frame."""
    pad = {k: np.concatenate([v, np.repeat(v[-1:], frames, axis=0)]) for k in ARRAYS if (v := getattr(clip, k)) is not None}
    return dataclasses.replace(clip, **pad)


# --- checkpoints ----------------------------------------------------------------


def save_checkpoint(path: Path, trainer: Trainer, schedule: Schedule, cfg: PolicyTrainConfig) -> None:
    infos = {
        "config": asdict(cfg),
        "schedule": schedule.state(),
        "amp": None if trainer.amp is None else {"disc": trainer.amp.disc.state_dict(), "opt": trainer.amp.opt.state_dict()},
        "rng": {"env": trainer.env.rng.bit_generator.state, "trainer": trainer.rng.bit_generator.state,
                "torch": torch.get_rng_state()},
    }
    tmp = path.with_suffix(".tmp")
    trainer.runner.save(str(tmp), infos)  # networks, PPO optimiser, observation normalisers, iteration
    tmp.replace(path)  # a kill mid-write never leaves a broken checkpoint


def load_checkpoint(path: Path, trainer: Trainer, schedule: Schedule) -> None:
    infos = trainer.runner.load(str(path), map_location=trainer.cfg.device)
    schedule.load(infos["schedule"])
    if trainer.amp is not None:
        trainer.amp.disc.load_state_dict(infos["amp"]["disc"])
        trainer.amp.opt.load_state_dict(infos["amp"]["opt"])
    trainer.env.rng.bit_generator.state = infos["rng"]["env"]
    trainer.rng.bit_generator.state = infos["rng"]["trainer"]
    torch.set_rng_state(infos["rng"]["torch"])


def init_networks(trainer: Trainer, path: Path, spec: PolicySpec) -> None:
    """Actor and critic (normalisers included) from another run's checkpoint, or the actor alone from an exported
    policy (`policy.onnx`, or `policy.onnx#k` for member k of an ensemble; the critic stays fresh: DAgger does not
    use it). Where that run observed the reference at fewer offsets, each new offset's inputs get zero weights (the
    networks act as before) and the normaliser statistics of the nearest old offset."""
    if split_member(path)[0].suffix == ".onnx":
        return _init_actor_from_onnx(trainer, path, spec)
    if not path.is_file():
        raise DataError(f"{path}: no checkpoint to start from (init)")
    ckpt = torch.load(path, weights_only=False, map_location=trainer.cfg.device)
    old = ckpt["infos"]["config"].get("ref_offsets") or REF_OFFSETS  # runs from before ref_offsets observed t+1..t+3
    if tuple(old) != spec.ref_offsets:
        try:
            source, known = _input_map(load_spec(Path(spec.xml_path), ref_offsets=tuple(old)), spec)
        except ValueError as e:  # the checkpoint's offsets are not valid
            raise DataError(f"{path}: cannot start from it ({e})") from None
        for part in ("actor_state_dict", "critic_state_dict"):
            sd = ckpt[part]
            for k in ("obs_normalizer._mean", "obs_normalizer._var", "obs_normalizer._std"):
                sd[k] = sd[k][:, source]
            w = sd["mlp.0.weight"][:, source]
            w[:, ~known] = 0.0
            sd["mlp.0.weight"] = w
    try:
        trainer.runner.alg.load(ckpt, {"actor": True, "critic": True}, strict=True)
    except RuntimeError as e:  # another network size or observation layout
        raise DataError(f"{path}: its networks do not fit this run ({str(e).splitlines()[0]})") from None


def _init_actor_from_onnx(trainer: Trainer, path: Path, spec: PolicySpec) -> None:
    file, member = split_member(path)
    try:
        sidecar = json.loads(file.with_suffix(".json").read_text())
    except (OSError, ValueError) as e:
        raise DataError(f"{file.with_suffix('.json')}: no readable sidecar beside the policy to start from ({type(e).__name__})") from None
    if sidecar.get("observation", {}).get("size") != spec.obs_dim:
        raise DataError(f"{file}: it observes {sidecar.get('observation', {}).get('size')} values, this run {spec.obs_dim}")
    found = actor_from_onnx(file, member)
    actor = trainer.runner.alg.actor
    std = torch.as_tensor(found.pop("denominator").copy()) - actor.obs_normalizer.eps
    state = actor.state_dict()
    for k, v in found.items():
        if k not in state or tuple(state[k].shape) != v.shape:
            raise DataError(f"{path}: its networks do not fit this run ({k}: {v.shape}, here "
                            f"{tuple(state[k].shape) if k in state else 'none'})")
        state[k] = torch.as_tensor(v.copy(), dtype=state[k].dtype)
    state["obs_normalizer._std"], state["obs_normalizer._var"] = std, std.square()
    # the statistics the network was fitted under: a large count keeps them where DAgger's updates would move them
    state["obs_normalizer.count"] = torch.tensor(10_000_000)
    actor.load_state_dict(state)


def _input_map(old: PolicySpec, new: PolicySpec) -> tuple[torch.Tensor, torch.Tensor]:
    """For every input of `new`: the index of the same (or, for a new reference offset, the nearest) input of `old`,
    and whether it is the same one. Both come from load_spec, so only ref_pos can differ."""
    source, known = [], []
    for name, _ in new.obs_layout:
        s_old, s_new = old.slices[name], new.slices[name]
        if name != "ref_pos":
            source.append(torch.arange(s_old.start, s_old.stop))
            known.append(torch.ones(s_new.stop - s_new.start, dtype=torch.bool))
            continue
        frame = (s_new.stop - s_new.start) // len(new.ref_offsets)
        for k in new.ref_offsets:
            i = int(np.argmin([abs(k - o) for o in old.ref_offsets]))
            source.append(s_old.start + i * frame + torch.arange(frame))
            known.append(torch.full((frame,), old.ref_offsets[i] == k))
    return torch.cat(source), torch.cat(known)


# --- the run ----------------------------------------------------------------------

LOG_FIELDS = ["iteration", "samples", "reward", "r_g", "r_amp", "r_energy", "r_default", "r_root", "w", "terminated",
              "amp_loss", "episodes_terminated", "episodes_completed", "success_rate", "assist", "actor_noise",
              "mismatch_prob", "learning_rate", "action_std", "seconds", "samples_per_s"]


def _keep_log_rows(log_path: Path, below: int) -> None:
    """Drop rows of iterations >= `below` (logged after the checkpoint a resumed run restarts from)."""
    rows = list(csv.DictReader(open(log_path)))
    with open(log_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, LOG_FIELDS)
        w.writeheader()
        w.writerows(r for r in rows if int(r["iteration"]) < below)


def train_policy(cfg: PolicyTrainConfig, resume: bool = False, progress: bool = True) -> Path:
    """Run (or resume) into cfg.out; returns the run folder."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt, log_path = out / "checkpoint.pt", out / "log.csv"
    # checkpoint.pt is written once the distillation is done; before that, its rounds are in distill_state
    distill_state = out / "distill-state.pt"
    if resume and not ckpt.exists() and not distill_state.exists():
        raise DataError(f"{ckpt}: no checkpoint to resume from")
    if not resume:
        distill_state.unlink(missing_ok=True)
    torch.set_num_threads(cfg.threads)

    spec = cfg.policy_spec()
    env_cfg = cfg.env_config()
    schedule = Schedule(cfg.curriculum_config(), cfg.iterations)
    schedule.apply(env_cfg)
    # Only the env holds the reference set (~2 GB for the CPU config): one with the extra data added
    # later replaces it rather than sitting beside it.
    extra_on = [bool(cfg.extra_data) and cfg.extra_data_from == 0]
    env = TrackingEnv(spec, load_reference_set(cfg, spec, extra_on[0]), env_cfg)
    trainer = Trainer(env, cfg.ppo_config())
    if resume and ckpt.exists():
        load_checkpoint(ckpt, trainer, schedule)
        schedule.apply(env_cfg)
    elif cfg.init:
        init_networks(trainer, Path(cfg.init), spec)
    (out / "config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")

    def maybe_add_extra(it: int) -> None:
        """From extra_data_from on, track the extra references too (episodes restart)."""
        if cfg.extra_data and not extra_on[0] and it >= cfg.extra_data_from:
            extra_on[0] = True
            env.set_references(load_reference_set(cfg, spec, True))
            trainer.vec.refresh()

    dcfg = cfg.distill_config()
    if dcfg is not None and not (resume and ckpt.exists()):
        maybe_add_extra(0)
        rows, refit_rows, rounds_student = distill(trainer, env, dcfg, progress, distill_state)
        for name, table in (("distill.csv", rows), ("refit.csv", refit_rows)):
            (out / name).unlink(missing_ok=True)  # a refit.csv left by an earlier run into this folder
            if table:
                with open(out / name, "w", newline="") as fh:
                    w = csv.DictWriter(fh, list(table[0]))
                    w.writeheader()
                    w.writerows(table)
        plot_distill(out / "distill.csv", out / "distill.png")
        trainer.vec.refresh()
        save_checkpoint(ckpt, trainer, schedule, cfg)
        distill_state.unlink(missing_ok=True)
        if rounds_student is not None:  # the rounds' own student as well: `humanx ensemble-policy` averages the two
            actor, refitted = trainer.runner.alg.actor, copy.deepcopy(trainer.runner.alg.actor.state_dict())
            actor.load_state_dict(rounds_student)
            export_policy(trainer.runner, spec, out / "rounds", {"task": "DAgger's round-by-round student, before the refit",
                                                                 "iterations": 0, "final_assist": 0.0, "distill": rows[-1],
                                                                 "config": asdict(cfg)})
            actor.load_state_dict(refitted)
        export_policy(trainer.runner, spec, out / "distilled", {"task": "distilled from the balance teacher, before PPO",
                                                                "iterations": 0, "final_assist": 0.0,
                                                                "distill": rows[-1], "refit": refit_rows[-1] if refit_rows else None,
                                                                "config": asdict(cfg)})

    runner = trainer.runner
    start = runner.current_learning_iteration
    new_log = not (resume and log_path.exists())
    if not new_log:
        _keep_log_rows(log_path, start)
    samples_per_it = trainer.cfg.steps_per_env * cfg.num_envs
    with open(log_path, "w" if new_log else "a", newline="") as fh:
        log = csv.DictWriter(fh, LOG_FIELDS, extrasaction="ignore")
        if new_log:
            log.writeheader()
        bar = tqdm(total=cfg.iterations, initial=start, desc="policy", disable=not progress)
        try:
            while runner.current_learning_iteration < cfg.iterations:
                it = runner.current_learning_iteration
                maybe_add_extra(it)
                for p in runner.alg.actor.parameters():
                    p.requires_grad_(it >= cfg.critic_warmup)
                row = trainer.iterate()
                schedule.update(it, row["episodes_terminated"], row["episodes_completed"])
                row.update(
                    iteration=it, samples=(it + 1) * samples_per_it, success_rate=schedule.success_rate(),
                    assist=env_cfg.assist, actor_noise=env_cfg.actor_noise, mismatch_prob=env_cfg.mismatch_prob,
                    learning_rate=runner.alg.learning_rate, action_std=float(runner.alg.get_policy().output_std.detach().mean()),
                    samples_per_s=samples_per_it / row["seconds"],
                )  # assist/noise/mismatch: what this iteration ran with
                log.writerow(row)
                schedule.apply(env_cfg)  # the next iteration's
                bar.set_postfix(reward=f"{row['reward']:.3f}", success=f"{row['success_rate']:.2f}",
                                assist=f"{row['assist']:.2f}")
                bar.update(1)
                if runner.current_learning_iteration % cfg.checkpoint_every == 0:
                    fh.flush()
                    save_checkpoint(ckpt, trainer, schedule, cfg)
        finally:
            save_checkpoint(ckpt, trainer, schedule, cfg)
            bar.close()

    rows = list(csv.DictReader(open(log_path)))
    if rows:
        plot_curves(log_path, out / "curves.png")
    last = rows[-1] if rows else {}  # no PPO iterations: the distilled policy as it is
    record = {
        "task": TASK, "data": cfg.data, "clips": env.refs.clips, "iterations": runner.current_learning_iteration,
        "samples": int(last.get("samples", 0)), "seed": cfg.seed, "final_assist": float(last.get("assist", 0.0)),
        "final_success_rate": _final(last, "success_rate"), "final_actor_noise": _final(last, "actor_noise"),
        "final_mismatch_prob": _final(last, "mismatch_prob"), "config": asdict(cfg),
    }
    if (out / "distill.csv").exists():
        record["distill"] = list(csv.DictReader(open(out / "distill.csv")))[-1]
    if (out / "refit.csv").exists():
        record["refit"] = list(csv.DictReader(open(out / "refit.csv")))[-1]
    export_policy(runner, spec, out, record)
    return out


def export_run(run: Path, out: Path) -> tuple[Path, Path]:
    """policy.onnx + policy.json from a run folder's checkpoint (finished or not) into `out`."""
    run = Path(run)
    ckpt = run / "checkpoint.pt"
    if not ckpt.exists():
        raise DataError(f"{ckpt}: no checkpoint")
    cfg = PolicyTrainConfig.load(run / "config.json")
    spec = cfg.policy_spec()
    clips = load_reference_clips(cfg)[:1]  # the networks' shapes need an env; its clips do not matter
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, clips)
    trainer = Trainer(TrackingEnv(spec, refs, EnvConfig(num_envs=1)), cfg.ppo_config())
    infos = trainer.runner.load(str(ckpt), map_location=trainer.cfg.device)
    rows = list(csv.DictReader(open(run / "log.csv"))) if (run / "log.csv").exists() else []
    last = rows[-1] if rows else {}
    record = {
        "task": TASK,
        "actor_aware": cfg.env.get("actor_aware", True), "data": cfg.data, "run": str(run),
        "iterations": trainer.runner.current_learning_iteration, "of_iterations": cfg.iterations,
        "samples": int(last.get("samples", 0)), "seed": cfg.seed,
        "final_assist": float(infos["schedule"]["level"]),
        "final_success_rate": _final(last, "success_rate"), "config": asdict(cfg),
    }
    return export_policy(trainer.runner, spec, out, record)


def _final(last_row: dict, key: str) -> float | None:
    """A value of the last PPO log row; None without PPO iterations (NaN would not be JSON)."""
    return float(last_row[key]) if key in last_row else None


def plot_distill(csv_path: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(csv_path)))
    r = [int(x["round"]) for x in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(r, [float(x["loss"]) for x in rows], label="student MSE to the teacher")
    ax.set_yscale("log"), ax.set_xlabel("DAgger round"), ax.set_ylabel("MSE (action units²)")
    ax2 = ax.twinx()
    ax2.plot(r, [float(x["beta"]) for x in rows], color="tab:green", lw=0.8, label="teacher share")
    ax2.plot(r, [float(x["fall_share"]) for x in rows], color="tab:red", lw=0.8, label="falls / episodes ended")
    ax2.set_ylim(0, 1.05)
    fig.legend(loc="center right", fontsize=8)
    ax.set_title("distillation of the balance teacher")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def plot_curves(log_path: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(log_path)))
    it = np.array([int(r["iteration"]) for r in rows])
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for k in ("reward", "r_g", "r_amp", "r_default", "r_root", "w"):
        axes[0].plot(it, col(k), label=k, lw=0.8)
    axes[0].set_title("reward terms (mean per step)"), axes[0].legend()
    for k in ("success_rate", "assist", "terminated"):
        axes[1].plot(it, col(k), label=k, lw=0.8)
    axes[1].plot(it, col("actor_noise") / max(col("actor_noise").max(), 1e-9), label="actor_noise (rel.)", lw=0.8)
    axes[1].plot(it, col("mismatch_prob") / max(col("mismatch_prob").max(), 1e-9), label="mismatch (rel.)", lw=0.8)
    axes[1].set_ylim(-0.05, 1.05), axes[1].set_title("curriculum"), axes[1].legend()
    axes[2].plot(it, col("amp_loss"), lw=0.8)
    axes[2].set_yscale("log"), axes[2].set_ylabel("AMP discriminator loss")
    std = axes[2].twinx()  # a different scale: the policy's mean action std
    std.plot(it, col("action_std"), color="tab:orange", lw=0.8)
    std.set_ylabel("action std", color="tab:orange")
    axes[2].set_title("discriminator loss (log), policy std")
    for a in axes:
        a.set_xlabel("iteration")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    plt.close(fig)
