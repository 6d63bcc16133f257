"""Offline reaction: roll the exported planner out over a whole actor motion, as the browser does.

Every S frames: take the last H frames of both people (the reactor's own
planned frames, the actor's REAL motion), canonicalise at the reactor, plan F
frames with the ONNX denoiser and the sidecar's DDIM loop, move the reactor's
plan to continue its history (representation.anchor_reactor), keep the reactor's
first S planned frames. The reactor's start (first H frames) is the clip's
person 1 when the clip has one, otherwise a standing body facing the actor.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ..body import JOINT_NAMES, make_skeleton
from ..body.skeleton import forward_kinematics
from ..data.clip import ACTOR, FPS, REACTOR, Clip, DataError
from . import representation as R
from .diffusion import Diffusion
from .export import ort_plan, session


class Planner:
    """planner.onnx + planner.json: plan(history world (H, 2, 22, 3), text) -> future world (F, 2, 22, 3)."""

    def __init__(self, onnx_path: Path, seed: int = 0):
        json_path = Path(onnx_path).with_suffix(".json")
        try:
            self.meta = json.loads(json_path.read_text())
            self.sess = session(str(onnx_path))
        except FileNotFoundError as e:
            raise DataError(f"{e.filename}: no such file") from None
        except Exception as e:
            raise DataError(f"{onnx_path}: cannot load the planner ({type(e).__name__}: {e})") from None
        m = self.meta
        self.H, self.F, self.D = m["history"], m["future"], m["features"]["dim"]
        self.norm = R.Normalizer(torch.tensor(m["normalisation"]["mean"]), torch.tensor(m["normalisation"]["std"]))
        self.diffusion = Diffusion(m["diffusion"]["T"])
        self.steps, self.cfg_scale = m["diffusion"]["steps"], m["cfg_scale"]
        self.stride = m["stride_default"]  # the page's re-plan stride
        self.rng = np.random.default_rng(seed)

    def use_steps(self, steps: int) -> None:
        """Sample with `steps` DDIM steps instead of the sidecar's (the page drops to fewer under load)."""
        try:
            self.diffusion.timesteps(steps)  # the sampler's own check of the range
        except ValueError:
            raise DataError(f"--steps {steps}: the planner's sampler takes 1..{self.diffusion.T} steps") from None
        self.steps = steps

    def plan(self, history: np.ndarray, text: np.ndarray | None) -> np.ndarray:
        hist = torch.from_numpy(history[None]).float()
        tf = R.canonical_transform(hist[:, -1, REACTOR])
        h = self.norm(R.encode(hist, tf)).numpy().astype(np.float32)
        emb = np.zeros((1, 384), np.float32) if text is None else text[None].astype(np.float32)
        mask = np.array([0.0 if text is None else 1.0], np.float32)
        x_T = self.rng.standard_normal((1, self.F, self.D)).astype(np.float32)
        z = ort_plan(self.sess, self.diffusion, h, emb, mask, x_T, self.steps, self.cfg_scale if text is not None else 1.0)
        return R.recover(self.norm.inverse(torch.from_numpy(z)), tf)[0].numpy()


def standing_reactor(actor: np.ndarray, frames: int, distance: float = 1.0) -> np.ndarray:
    """A body standing in the default pose (arms down, as the page's idle reactor), `distance` metres in
    front of the actor's first pose, facing it. (The rest pose is a T-pose: a planner handed one starts
    every reaction from raised arms.)"""
    skel = make_skeleton(1.70)
    stand, _ = forward_kinematics(skel, np.zeros(3), np.eye(3), skel.default_pose)
    stand[:, 1] += skel.rest[:, 1].min() - stand[:, 1].min()  # feet as low as the rest pose's
    a = torch.from_numpy(actor[0]).float()
    yaw = float(R.heading(a))
    fwd = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    body = R.rotate_y(torch.from_numpy(stand - stand[0]), torch.tensor(yaw + np.pi, dtype=torch.float64)).numpy()
    pelvis = np.array([actor[0, 0, 0], stand[0, 1], actor[0, 0, 2]]) + distance * fwd
    return np.repeat((body + pelvis)[None], frames, 0).astype(np.float32)


def react(planner: Planner, clip: Clip, prompt: str | None = None, stride: int | None = None, start: str = "clip",
          embedding: np.ndarray | None = None) -> np.ndarray:
    """-> reactor world positions (T, 22, 3) for the clip's actor motion; `embedding`: the prompt's text
    embedding already made (e.g. a preset's from prompts.json) instead of `prompt`; `stride` defaults to the
    sidecar's (the page's)."""
    H, F = planner.H, planner.F
    stride = planner.stride if stride is None else stride
    actor = clip.positions[:, ACTOR]
    T = len(actor)
    if T < H + 1:
        raise DataError(f"the actor motion has {T} frames; the planner needs more than its {H}-frame history")
    if not 1 <= stride <= F:
        raise DataError(f"stride {stride} must be in 1..{F}")
    if start == "clip":
        reactor = clip.positions[:H, REACTOR].copy()
    else:
        # as far from the actor as the clip's reactor starts: the page's idle reactor when a clip is played to it
        gap = 1.0 if clip.meta.get("actor_only") else float(np.linalg.norm(clip.positions[0, ACTOR, 0, [0, 2]] - clip.positions[0, REACTOR, 0, [0, 2]]))
        reactor = standing_reactor(actor, H, gap)
    text = embedding
    if prompt and text is None:
        from .text import embed

        text = embed([prompt])[0]
    out = list(reactor)
    t = H
    while t < T:
        hist = np.stack([actor[t - H : t], np.stack(out[t - H : t])], 1)
        future = R.anchor_reactor(planner.plan(hist, text), hist)
        out.extend(future[: min(stride, T - t), REACTOR])
        t = len(out)
    return np.stack(out).astype(np.float32)


def calm_scene(frames: int, distance: float = 1.5, turned: float = 0.0) -> Clip:
    """The calm case's `frames` frames: a still actor at the origin and the reactor standing `distance` m in
    front of them, facing them, then turned `turned` degrees to its left about its pelvis."""
    actor = np.repeat(standing_reactor(np.zeros((1, len(JOINT_NAMES), 3), np.float32), 1, 0.0), frames, 0)
    body = standing_reactor(actor, 1, distance)[0]
    body = R.rotate_y(torch.from_numpy(body - body[0]), torch.tensor(np.radians(turned), dtype=torch.float64)).numpy() + body[0]
    return Clip(np.stack([actor, np.repeat(body[None], frames, 0)], 1), [], "idle")


def calm(planner: Planner, seconds: float = 30.0, seeds: int = 20, stride: int | None = None, distance: float = 1.5,
         turned: float = 0.0) -> dict:
    """The page's calm case offline: no prompt, a still actor `distance` m away, the reactor standing facing
    them; the planner re-plans every `stride` frames from its own plan (the page's loop under PD tracking).
    -> per seed and whole second (seeds, seconds): "drift_m", the largest horizontal pelvis drift from the
    start so far; "wrist_m", the most either wrist has risen relative to the pelvis so far (a reactor
    that stands in place but lifts a hand is not calm either); "pelvis_m", the pelvis height; "turn_deg", the
    heading's change since the start, + to the reactor's left (a reactor that turns away is not calm either;
    one started `turned` degrees off that faces the actor again ends at -turned)."""
    H = planner.H
    T = int(round(seconds * FPS))
    scene = calm_scene(H + T, distance, turned)
    wrists = [JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("right_wrist")]
    drift, wrist, pelvis, turn = [], [], [], []
    for seed in range(seeds):
        planner.rng = np.random.default_rng(seed)
        x = react(planner, scene, stride=stride)[H:]
        root = x[:, 0]
        d = np.maximum.accumulate(np.linalg.norm(root[:, [0, 2]] - root[0, [0, 2]], axis=-1))
        lift = x[:, wrists, 1] - root[:, None, 1]
        w = np.maximum.accumulate((lift - lift[0]).max(1))
        at = np.arange(FPS - 1, T, FPS)
        drift.append(d[at])
        wrist.append(w[at])
        pelvis.append(root[at, 1])
        yaw = np.unwrap(R.heading(torch.from_numpy(x)).numpy())
        turn.append(np.degrees(yaw[at] - yaw[0]))
    return {"drift_m": np.array(drift), "wrist_m": np.array(wrist), "pelvis_m": np.array(pelvis), "turn_deg": np.array(turn)}


def answers(planner: Planner, clips: list[Clip], presets: list[dict], start: str = "clip") -> dict[str, np.ndarray]:
    """The page's two prompted quality tests offline: every clip of kind "wave" played as the actor with the
    wave preset, every "handshake" clip with the handshake preset (embeddings from prompts.json), the reactor
    starting from the clip's own first H frames (start "clip"), or standing still in the default pose as
    far from the actor as the clip's reactor, facing it (start "standing": the page's idle reactor, which
    has to begin the answer itself). -> {"wave": the highest either reactor wrist rose above its head (m,
    > 0 passes), "handshake": the closest reactor wrist came to the actor's right wrist (m), "walk_lift_m" / "walk_slide_mps":
    (clips, 2) walking_feet of the handshake reactors, planned and the clip's own, "make_way_m": (clips, 2) the closest
    the planned and the clip's own reactor's pelvis came to the actor's in the MAKE_WAY_KINDS clips, without a prompt}."""
    j = {n: JOINT_NAMES.index(n) for n in ("head", "left_wrist", "right_wrist")}
    out, walks = {}, []
    for kind in ("wave", "handshake"):
        preset = next((p for p in presets if p.get("kind") == kind), None)
        if preset is None:
            raise DataError(f"prompts.json has no {kind} preset")
        text = np.asarray(preset["embedding"], np.float32)
        values = []
        for clip in (c for c in clips if c.kind == kind):
            x = react(planner, clip, embedding=text, start=start)
            if kind == "wave":
                values.append((x[:, [j["left_wrist"], j["right_wrist"]], 1].max(1) - x[:, j["head"], 1]).max())
            else:
                hand = clip.positions[:, ACTOR, j["right_wrist"]]
                values.append(np.linalg.norm(x[:, [j["left_wrist"], j["right_wrist"]]] - hand[:, None], axis=-1).min())
                walks.append((walking_feet(x), walking_feet(clip.positions[:, REACTOR])))
        out[kind] = np.array(values)
    # the handshake reactors walk up: their feet, planned and recorded (NaN where one does not walk)
    for k in ("lift_m", "slide_mps"):
        out[f"walk_{k}"] = np.array([[np.nan if w is None else w[k] for w in pair] for pair in walks]).reshape(-1, 2)
    # the actor walks at the reactor, no prompt (the page's default): how close the two pelvises come
    out["make_way_m"] = np.array([[closest_pelvises(react(planner, c, start=start), c.positions[:, ACTOR]),
                                   closest_pelvises(c.positions[:, REACTOR], c.positions[:, ACTOR])]
                                  for c in clips if c.kind in MAKE_WAY_KINDS]).reshape(-1, 2)
    return out


MAKE_WAY_KINDS = ("walk_at", "walk_in")  # walk_in: scripts/walk-in-clips.py


def closest_pelvises(reactor: np.ndarray, actor: np.ndarray) -> float:
    """The closest the two pelvises come over the floor (m), reactor and actor (T, 22, 3) Y-up world."""
    return float(np.linalg.norm(reactor[:, 0, [0, 2]] - actor[:, 0, [0, 2]], axis=-1).min())


WALKING_MPS = 0.3  # the pelvis walks: faster than this over the floor
ON_FLOOR_M = 0.02  # an ankle within this of its standing height is on the floor


def walking_feet(x: np.ndarray) -> dict[str, float] | None:
    """How a motion's feet walk (x (T, 22, 3) Y-up world): over the frames in which the pelvis moves faster
    than WALKING_MPS over the floor, "lift_m" is the highest either ankle rose above its standing height
    (the 5th percentile of its height over the motion) and "slide_mps" the mean speed over the floor of an
    ankle that is on the floor (within ON_FLOOR_M of that height). A walk that steps lifts its feet and
    keeps the planted one still; a gliding one does neither. None when the pelvis never walks."""
    speed = lambda p: np.linalg.norm(np.diff(p[..., [0, 2]], axis=0), axis=-1) * FPS  # noqa: E731
    walking = speed(x[:, 0]) > WALKING_MPS
    if not walking.any():
        return None
    ankles = x[:, [JOINT_NAMES.index("left_ankle"), JOINT_NAMES.index("right_ankle")]]
    above = ankles[:, :, 1] - np.percentile(ankles[:, :, 1], 5, axis=0)
    lift = above[1:][walking].max()
    planted = (above[1:] < ON_FLOOR_M) & (above[:-1] < ON_FLOOR_M) & walking[:, None]
    slide = speed(ankles)[planted].mean() if planted.any() else 0.0
    return {"lift_m": float(lift), "slide_mps": float(slide)}


def write_motion(path: Path, reactor: np.ndarray, prompt: str | None, source: str, actor_clip: int = 0) -> None:
    """The reactor's motion as the project's JSON at `path` and as BVH beside it (same stem).
    The BVH skeleton is the reactor's body as its first (given, not planned) frame shows it."""
    from ..data.bvh import write_bvh
    from ..data.mocap import estimate_height

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({
        "fps": FPS, "joints": JOINT_NAMES, "frames": len(reactor), "frame": "Y-up world metres",
        "person": "reactor", "prompt": prompt or "", "actor_source": source, "actor_clip": actor_clip,
        "positions": np.round(reactor, 5).tolist(),
    }))
    write_bvh(path.with_suffix(".bvh"), reactor, height=estimate_height(reactor[:1]))


def load_actor(path: Path, index: int = 0) -> Clip:
    """The actor's motion: a clip .npz (clip `index`; person 0 is the actor), one person's BVH
    file (e.g. the actor of a paired-BVH take), one InterHuman person (.npy of motions_processed/),
    or a JSON {"positions": (T, 22, 3) or (T, 2, 22, 3)}. A lone actor gets a standing reactor."""
    from ..data.clip import load_clips

    if path.suffix == ".npz":
        clips = load_clips(path)
        if not 0 <= index < len(clips):
            raise DataError(f"{path}: has {len(clips)} clips, no clip {index}")
        return clips[index]
    if path.suffix in (".bvh", ".npy"):
        from ..data.mocap import estimate_height, to_clip_frame

        if path.suffix == ".bvh":
            from ..data.bvh import load_bvh_person

            pos, height = load_bvh_person(path)
        else:
            from ..data.interhuman import load_person

            pos = load_person(path)
            height = estimate_height(pos)
        pos = to_clip_frame(np.stack([pos, pos], 1), (height, height))  # placed by the actor (person 0)
        pos[:, 1] = 0.0
        return Clip(pos, [], "unknown", source=str(path), heights=(height, height), meta={"actor_only": True})
    try:
        pos = np.asarray(json.loads(path.read_text())["positions"], np.float32)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise DataError(f"{path}: not a motion JSON with 'positions' ({type(e).__name__}: {e})") from None
    if pos.ndim == 3 and pos.shape[1:] == (len(JOINT_NAMES), 3):
        pos = np.stack([pos, np.zeros_like(pos)], 1)  # actor only: the reactor will start standing
        return Clip(pos, [], "unknown", source=str(path), meta={"actor_only": True})
    try:
        return Clip(pos, [], "unknown", source=str(path))
    except DataError as e:
        raise DataError(f"{path}: {e}") from None


def _foot_skate(x: np.ndarray) -> float:
    """Mean horizontal foot speed (m/s) while a foot is within 5 cm of its lowest height."""
    feet = x[:, R.FEET]
    low = (feet[..., 1] < feet[..., 1].min(0) + 0.05)[1:]
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * FPS
    return float((speed * low).sum() / max(low.sum(), 1))


def _closest(actor: np.ndarray, x: np.ndarray) -> float:
    """Mean over frames of the closest actor-to-reactor key-joint distance."""
    a, r = actor[:, R.FIELD_JOINTS], x[:, R.FIELD_JOINTS]
    return float(np.linalg.norm(a[:, :, None] - r[:, None], axis=-1).min((1, 2)).mean())


def motion_metrics(reactor: np.ndarray, clip: Clip, H: int) -> dict:
    """Planned reactor vs the clip's own reactor over the planned frames, and a reactor frozen at its
    last history frame as the do-nothing baseline."""
    gt, rx, actor = clip.positions[H:, REACTOR], reactor[H:], clip.positions[H:, ACTOR]
    still = np.repeat(clip.positions[H - 1 : H, REACTOR], len(gt), 0)
    return {"mpjpe_m": float(np.linalg.norm(rx - gt, axis=-1).mean()),
            "mpjpe_frozen_m": float(np.linalg.norm(still - gt, axis=-1).mean()),
            "root_error_m": float(np.linalg.norm(rx[:, 0, [0, 2]] - gt[:, 0, [0, 2]], axis=-1).mean()),
            "foot_skate_m_s": _foot_skate(rx), "foot_skate_gt_m_s": _foot_skate(gt),
            "closest_key_joint_m": _closest(actor, rx), "closest_key_joint_gt_m": _closest(actor, gt)}
