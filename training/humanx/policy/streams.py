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

from ..axes import to_mujoco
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


def first_plan_t0(stream: dict) -> float:
    """The page's time of the first reference message: frame 0 of stream_qpos and stream_clip."""
    return next(m["t0"] for m in stream["messages"] if m["type"] == "reference")


def _plans(stream: dict, model: mujoco.MjModel) -> tuple[list[np.ndarray], np.ndarray]:
    """Every reference message's frames as the sim body's qpos, and the messages' t0."""
    msgs = [m for m in stream["messages"] if m["type"] == "reference"]
    return [qpos_from_page(model, stream["dofs"], m["data"]) for m in msgs], np.array([m["t0"] for m in msgs])


def _queued(plans: list[np.ndarray], t0s: np.ndarray, fps: float, k: int) -> tuple[np.ndarray, int]:
    """The plan queued at control step k (counted from the first message's t0: the latest that has started), and
    step k's frame in it."""
    t = t0s[0] + k / fps
    i = int(np.flatnonzero(t0s <= t + 1e-6)[-1])
    return plans[i], int(round((t - t0s[i]) * fps))


def stream_qpos(stream: dict, model: mujoco.MjModel, fps: float, hold_frames: int = 0) -> np.ndarray:
    """(T, nq) reactor qpos, one per control step from the first message's t0, then `hold_frames` of the last."""
    return _queued_qpos(*_plans(stream, model), model, fps, hold_frames)


def _queued_qpos(plans: list[np.ndarray], t0s: np.ndarray, model: mujoco.MjModel, fps: float, hold_frames: int = 0) -> np.ndarray:
    """stream_qpos from the stream's plans (_plans)."""
    T = int(round((t0s[-1] - t0s[0]) * fps)) + len(plans[-1])
    out = np.zeros((T + hold_frames, model.nq))
    for k in range(T):
        plan, j = _queued(plans, t0s, fps, k)
        out[k] = plan[min(len(plan) - 1, j)]
    out[T:] = out[T - 1]
    return out


def stream_window(stream: dict, model: mujoco.MjModel, fps: float, offsets: tuple[int, ...], body_ids: list[int],
                  frames: int) -> np.ndarray:
    """(frames, len(offsets), len(body_ids), 3): the reference joints at t+k that the page's policy saw at each
    control step t. The physics worker samples them from the plan queued *then* (held at its end), not from the
    plans that replaced it later, as stream_qpos's frames ahead would be (simulation.ts, updatePolicyInputs)."""
    plans, t0s = _plans(stream, model)
    data, out = mujoco.MjData(model), np.empty((frames, len(offsets), len(body_ids), 3), np.float32)
    for k in range(frames):
        plan, j = _queued(plans, t0s, fps, k)
        for n, o in enumerate(offsets):
            data.qpos[:] = plan[min(len(plan) - 1, j + o)]
            mujoco.mj_kinematics(model, data)
            out[k, n] = data.xpos[body_ids]
    return out


def stream_clip(stream: dict, frames: int, fps: float) -> Clip:
    """The captured actor at each of `frames` control steps from the first message's t0 (both people's slots hold
    it: the reactor's come from stream_qpos)."""
    t0 = first_plan_t0(stream)
    times = np.array([r["t"] for r in stream["trace"]])
    joints = np.array([r["actor"] for r in stream["trace"]], dtype=np.float64)  # (N, 22, 3) Y-up
    at = np.minimum(t0 + np.arange(frames) / fps, times[-1])
    actor = np.stack([np.interp(at, times, joints[:, j, c]) for j in range(joints.shape[1]) for c in range(3)], 1)
    actor = actor.reshape(frames, joints.shape[1], 3)
    return Clip(positions=np.repeat(actor[:, None], 2, 1).astype(np.float32), texts=[], kind="page-stream", source="page")


def frames_before_standup(stream: dict, fps: float, margin: float) -> int | None:
    """Control steps of stream_qpos that come `margin` s or more before the trace's first stand-up (None: it has
    none). After a fall the page's plans chase the falling body (in a recording the reference went to 1.6 m/s);
    the look-ahead teacher itself falls on them, so they teach nothing."""
    trace = stream["trace"]
    resets = [r.get("resets", 0) for r in trace]
    first = next((r["t"] for r, n in zip(trace, resets) if n > resets[0]), None)
    if first is None:
        return None
    t0 = first_plan_t0(stream)
    return max(0, int(np.floor((first - margin - t0) * fps)))


def stream_pieces(paths: list[str], model: mujoco.MjModel, fps: float, piece: int,
                  until_standup: float | None = None) -> tuple[list[Clip], list[np.ndarray]]:
    """Each stream cut into references of `piece` frames (a shorter rest is kept if it has a second of frames):
    clips and their reactor qpos, for build_reference_set. With `until_standup`, only what comes that many seconds
    or more before a stream's first stand-up (frames_before_standup)."""
    clips, qpos = [], []
    for path in paths:
        stream = load_stream(Path(path))
        q = stream_qpos(stream, model, fps)
        if until_standup is not None and (end := frames_before_standup(stream, fps, until_standup)) is not None:
            q = q[:end]
        clip = stream_clip(stream, len(q), fps)
        for s in range(0, len(q), piece):
            if len(q) - s < fps:
                break
            clips.append(Clip(positions=clip.positions[s : s + piece], texts=[], kind="page-stream", source="page",
                              meta={"stream": str(path), "from_frame": s}))
            qpos.append(q[s : s + piece])
    return clips, qpos


SLIDE_UP = 0.01  # m above the lower planted ankle of the reference's first frame: on the floor
SLIDE_SPEED = 0.1  # m/s over the floor: sliding (a planted foot does not move)
TAKEOVER_M = 0.01  # m over the floor between two plans' planted foot: a jump the cross-fade turns into a slide


def _takeover_jumps(plans: list[np.ndarray], t0s: np.ndarray, model: mujoco.MjModel, fps: float, stand: float,
                    after: int) -> np.ndarray:
    """Per reference message after the first: 1 where an ankle that the plan it replaced and the new one both have
    planted (within SLIDE_UP of the floor at the take-over and `after` frames later) is more than TAKEOVER_M apart
    between them `after` frames on, 0 where they agree, NaN where neither ankle is planted in both."""
    data, ankles = mujoco.MjData(model), [model.body(n).id for n in ("left_ankle", "right_ankle")]

    def at(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return data.xpos[ankles].copy()

    out = np.full(len(plans), np.nan)
    for i in range(1, len(plans)):
        old, new, k = plans[i - 1], plans[i], int(round((t0s[i] - t0s[i - 1]) * fps))
        if not (0 <= k and k + after < len(old) and after < len(new)):
            continue
        o0, o1, n0, n1 = at(old[k]), at(old[k + after]), at(new[0]), at(new[after])
        planted = np.max([o0[:, 2], o1[:, 2], n0[:, 2], n1[:, 2]], axis=0) < stand + SLIDE_UP
        if planted.any():
            out[i] = float((np.linalg.norm((n1 - o1)[planted, :2], axis=1) > TAKEOVER_M).any())
    return out


def stream_timeline(stream: dict, model: mujoco.MjModel, fps: float, window: float = 1.0, fade: int = 5) -> list[dict]:
    """What the recorded body did against its reference, per `window` seconds of the trace (`scripts/stream-timeline.py` prints it).

    Each row: `t` (s from the trace's start), `ref_speed` (the reference pelvis's mean ground speed, m/s),
    `ref_ankle_up` (its highest ankle above the first frame's lower one, m: a step), `body_speed` (the simulated
    pelvis's median ground speed), `body_ref` (its largest ground distance from the reference's pelvis, m),
    `actor` (the nearest ground distance between the two pelvises, m), `ref_foot_slide` (the share of the window's
    reference frames in which an ankle within SLIDE_UP m of the floor moves faster than SLIDE_SPEED over it: a planted
    foot that slides, which no simulated foot can follow), `ref_takeover_jump` (the share of the window's plan
    take-overs after which a foot planted in both plans is more than TAKEOVER_M from where the replaced plan had it,
    `fade` frames on: the page's cross-fade, PlannerSettings.fade, slides it there; NaN without a take-over) and
    `standups` (resets since the start).
    """
    plans, t0s = _plans(stream, model)
    q = _queued_qpos(plans, t0s, model, fps)
    t_ref0 = first_plan_t0(stream)
    data, bodies = mujoco.MjData(model), [model.body(n).id for n in ("pelvis", "left_ankle", "right_ankle")]
    ref = np.zeros((len(q), 3, 3))
    for k in range(len(q)):
        data.qpos[:] = q[k]
        mujoco.mj_kinematics(model, data)
        ref[k] = data.xpos[bodies]
    ref_speed = np.r_[0.0, np.linalg.norm(np.diff(ref[:, 0, :2], axis=0), axis=1) * fps]
    stand = float(ref[0, 1:, 2].min())
    ankle_speed = np.r_[np.zeros((1, 2)), np.linalg.norm(np.diff(ref[:, 1:, :2], axis=0), axis=2) * fps]
    slide = ((ref[:, 1:, 2] < stand + SLIDE_UP) & (ankle_speed > SLIDE_SPEED)).any(1)
    jumps = _takeover_jumps(plans, t0s, model, fps, stand, fade)

    trace = stream["trace"]
    t = np.array([r["t"] for r in trace])
    body = to_mujoco(np.array([r["reactor"][0] for r in trace]))
    actor = to_mujoco(np.array([r["actor"][0] for r in trace]))
    resets = np.array([r["resets"] for r in trace]) - trace[0]["resets"]
    k = np.clip(np.round((t - t_ref0) * fps).astype(int), 0, len(q) - 1)
    body_ref = np.linalg.norm((body - ref[k, 0])[:, :2], axis=1)
    near = np.linalg.norm((actor - body)[:, :2], axis=1)
    body_speed = np.r_[0.0, np.linalg.norm(np.diff(body[:, :2], axis=0), axis=1) / np.maximum(np.diff(t), 1e-6)]
    rows, rel = [], t - t[0]
    for a in np.arange(0.0, rel[-1], window):
        w = (rel >= a) & (rel < a + window)
        if w.sum() < 2:
            continue
        kw = np.unique(k[w])
        jw = jumps[(t0s - t[0] >= a) & (t0s - t[0] < a + window) & np.isfinite(jumps)]
        rows.append({"t": float(a), "ref_speed": float(ref_speed[kw].mean()), "ref_ankle_up": float(ref[kw, 1:, 2].max() - stand),
                     "body_speed": float(np.median(body_speed[w])), "body_ref": float(body_ref[w].max()),
                     "actor": float(near[w].min()), "ref_foot_slide": float(slide[kw].mean()),
                     "ref_takeover_jump": float(jw.mean()) if len(jw) else float("nan"),
                     "standups": int(resets[w].max())})
    return rows
