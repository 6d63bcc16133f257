"""Reference streams recorded in the page (bench/record-stream.mjs), as tracking references.

A stream holds every `reference` message that the page's physics worker was sent (Y-up root pose + hinge angles
in skeleton.json's dof order, 30 fps, each replacing what was queued from its t0 on) and a trace of the captured
actor. As a reference: at every control step the latest message that has started, at that step's frame; the
actor's joints interpolated to each step are y_real and ŷ. `scripts/replay-stream.py` tracks one;
`humanx train-policy` can distil on pieces of several (the config's `page_streams`), so that the student sees the
page's plans and not only the data set's.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from ..data.clip import Clip
from .reference import qpos_from_page


class StreamError(ValueError):
    """A file that is not a recorded stream; the message names it."""


def load_stream(path: Path) -> dict:
    try:
        stream = json.loads(Path(path).read_text())
        if not any(m["type"] == "reference" for m in stream["messages"]) or not stream["trace"] or not stream["dofs"]:
            raise ValueError("no reference message, trace or dofs")
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise StreamError(f"{path}: not a recorded stream ({type(e).__name__}: {e})") from None
    return stream


def stream_qpos(stream: dict, model: mujoco.MjModel, fps: float, hold_frames: int = 0) -> np.ndarray:
    """(T, nq) reactor qpos, one per control step from the first message's t0, then `hold_frames` of the last."""
    msgs = [m for m in stream["messages"] if m["type"] == "reference"]
    plans = [qpos_from_page(model, stream["dofs"], m["data"]) for m in msgs]
    t0s = np.array([m["t0"] for m in msgs])
    T = int(round((t0s[-1] - t0s[0]) * fps)) + len(plans[-1])
    out = np.zeros((T + hold_frames, model.nq))
    for k in range(T):
        t = t0s[0] + k / fps
        i = int(np.flatnonzero(t0s <= t + 1e-6)[-1])
        out[k] = plans[i][min(len(plans[i]) - 1, int(round((t - t0s[i]) * fps)))]
    out[T:] = out[T - 1]
    return out


def stream_clip(stream: dict, frames: int, fps: float) -> Clip:
    """The captured actor at each of `frames` control steps from the first message's t0 (both people's slots hold
    it: the reactor's come from stream_qpos)."""
    t0 = next(m["t0"] for m in stream["messages"] if m["type"] == "reference")
    times = np.array([r["t"] for r in stream["trace"]])
    joints = np.array([r["actor"] for r in stream["trace"]], dtype=np.float64)  # (N, 22, 3) Y-up
    at = np.minimum(t0 + np.arange(frames) / fps, times[-1])
    actor = np.stack([np.interp(at, times, joints[:, j, c]) for j in range(joints.shape[1]) for c in range(3)], 1)
    actor = actor.reshape(frames, joints.shape[1], 3)
    return Clip(positions=np.repeat(actor[:, None], 2, 1).astype(np.float32), texts=[], kind="page-stream", source="page")


def stream_pieces(paths: list[str], model: mujoco.MjModel, fps: float, piece: int) -> tuple[list[Clip], list[np.ndarray]]:
    """Each stream cut into references of `piece` frames (a shorter rest is kept if it has a second of frames):
    clips and their reactor qpos, for build_reference_set."""
    clips, qpos = [], []
    for path in paths:
        stream = load_stream(Path(path))
        q = stream_qpos(stream, model, fps)
        clip = stream_clip(stream, len(q), fps)
        for s in range(0, len(q), piece):
            if len(q) - s < fps:
                break
            clips.append(Clip(positions=clip.positions[s : s + piece], texts=[], kind="page-stream", source="page",
                              meta={"stream": str(path), "from_frame": s}))
            qpos.append(q[s : s + piece])
    return clips, qpos
