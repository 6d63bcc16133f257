"""Does a controller step back to a still reference it was moved off? (`humanx eval-recovery`)

In the page, the reactor's body ends up some centimetres off a standing reference all the time (after a stand-up, a
shuffle of the plan, a nudge), and the planner's history follows the body only beyond a deadband. Traced in a
recording (docs/policy/README.md, "Off a still reference"): a student started 0.2 m off a standing reference walked
off and fell in 5 of 6 cases, while the look-ahead teacher was back on it within 0.7 s (on the test clips' standing
windows it falls too). The test clips start every episode on its reference, so Tab. 8 does not see this. Radius 0
is the windows' own difficulty.

Here: windows of test clips where the reactor's reference stands (its pelvis moves less than `still_speed` m/s on
average, held for `seconds`), each started with the body moved `radius` m off its reference in `directions`
directions (around its heading), tracked with no assist. A run *recovered* when the head stayed up and the pelvis
ends within `near` m of the reference's; *fell* when the head went below the fall line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..data.clip import ARRAYS, REACTOR, Clip
from .evaluate import MakeAct, rollout
from .reference import build_reference_set
from .spec import FALL_HEAD_FRAC, PolicySpec


@dataclass
class RecoveryBudget:
    radii: tuple[float, ...] = (0.1, 0.2, 0.3)  # m
    directions: int = 4
    seconds: float = 3.0
    windows: int = 24  # still windows, at most one per clip
    still_speed: float = 0.05  # m/s, the reference pelvis's mean ground speed over a window
    near: float = 0.1  # m
    push: float = 0.0  # m/s: every body also starts sliding at this speed, in its run's direction
    envs: int = 32


def still_windows(clips: list[Clip], frames: int, fps: float, speed: float, count: int) -> list[Clip]:
    """The first window of `frames` frames in each clip where the reactor's pelvis moves less than `speed` m/s on
    average (Y-up ground plane x, z), cut out as a clip of its own; at most `count`, spread over the clips' order."""
    out = []
    for c in clips:
        p = c.positions[:, REACTOR, 0][:, [0, 2]]
        step = np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1)]
        moved = np.convolve(step, np.ones(frames - 1), "valid")[1:]  # path length over frames [s, s + frames)
        ok = np.flatnonzero(moved < speed * (frames - 1) / fps)
        if len(ok):
            s = int(ok[0])
            parts = {n: getattr(c, n)[s : s + frames] for n in ARRAYS if getattr(c, n) is not None}
            out.append(Clip(texts=c.texts, kind=c.kind, source=c.source, heights=c.heights,
                            meta={**c.meta, "from_frame": s}, **parts))
    if len(out) > count:
        out = [out[i] for i in np.linspace(0, len(out) - 1, count).round().astype(int)]
    return out


def offset_recovery(spec: PolicySpec, clips: list[Clip], make_act: MakeAct, budget: RecoveryBudget,
                    log=print) -> dict:
    """Per radius: the share of (window x direction) runs that recovered and that fell, and the median final distance."""
    t0 = time.perf_counter()
    frames = int(round(budget.seconds * spec.fps)) + 1
    windows = still_windows(clips, frames, spec.fps, budget.still_speed, budget.windows)
    if not windows:
        raise ValueError(f"no reference stands still for {budget.seconds:g} s in these clips")
    # every (window, radius, direction), each run a reference of its own; the direction is taken around the
    # reference's own heading
    runs = [(w, r, k) for w in range(len(windows)) for r in budget.radii for k in range(budget.directions)]
    refs = build_reference_set(mujoco.MjModel.from_xml_path(spec.xml_path), spec, [windows[w] for w, _, _ in runs])
    fwd = refs.rot[refs.starts, 0, :, 0]  # the pelvis's body x axis is the person's forward
    ang = np.arctan2(fwd[:, 1], fwd[:, 0]) + np.array([2 * np.pi * k / budget.directions for _, _, k in runs])
    radius = np.array([r for _, r, _ in runs])
    shifts = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(len(runs))], 1)
    pushes = budget.push * np.stack([np.cos(ang), np.sin(ang)], 1) if budget.push else None
    trajs, _ = rollout(spec, refs, make_act, 0.0, budget.envs, shifts=shifts, pushes=pushes)
    head = spec.joint_names.index("head")
    fell = np.array([t[:, head, 2].min() < FALL_HEAD_FRAC * spec.height for t in trajs])
    final = np.linalg.norm(np.stack([t[-1, 0, :2] for t in trajs]) - refs.pos[refs.starts + refs.lengths - 1, 0, :2], axis=1)
    rows = []
    for r in budget.radii:
        m = radius == r
        rows.append({"radius_m": r, "runs": int(m.sum()), "recovered": float(np.mean(~fell[m] & (final[m] < budget.near))),
                     "fell": float(fell[m].mean()), "median_final_m": float(np.median(final[m]))})
    log(f"{len(windows)} still windows of {budget.seconds:g} s x {len(budget.radii)} radii x {budget.directions} "
        f"directions ({time.perf_counter() - t0:.0f} s)")
    per_run = [{"window": w, "kind": windows[w].kind, "radius_m": r, "direction": k, "fell": bool(fell[i]),
                "final_m": float(final[i])} for i, (w, r, k) in enumerate(runs)]
    return {"windows": len(windows), "kinds": sorted({w.kind for w in windows}), "rows": rows, "per_run": per_run}

