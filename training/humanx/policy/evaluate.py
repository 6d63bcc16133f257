"""`humanx eval-policy`: the tracking policy on held-out reactions, in the layout of Tab. 8 (supplementary C.4).

Each test clip's reactor motion is tracked by the simulated reactor from the
clip's first frame (the reference state) to its last, with the clip's own actor
as y_real (no capture noise, no mismatch: ŷ = y_real, so w = 0). Rows:

- "PD + assist": zero actions, i.e. the plain PD tracker (spec.actions_to_ctrl
  around the reference's next joint angles), with the root assist at `assist`;
- "PHC (no actor-aware terms)" and "Ours (actor-aware)": an exported
  policy.onnx each, run deterministically in onnxruntime (CPU, 1 thread) on the
  training env's own observation (TrackingEnv.observe), without assist;
- "Balance teacher" (optional): teacher.BalanceTeacher, the controller the
  policy is distilled from, without assist. It reads privileged state (contacts,
  Jacobians), so it is not a row of the paper's table: it is the ceiling that
  distillation starts from;
- "Look-ahead teacher" (optional): lookahead.LookaheadTeacher, the balance
  teacher steered by short roll-outs of itself (privileged too; ~34x slower).

As in the paper, reactor-actor collisions are switched off during the
evaluation (the actor's kinematic geoms collide with nothing), otherwise the
actor's bodies push the reactor away and the interpenetration volume is about 0
by construction. Envs are not reset on a fall (EnvConfig.auto_reset = False):
every episode runs to its clip's end and a fall is recorded, not restarted.

Metrics (PHC's definitions, on the 22 joints of the simulated body against the
reference joints of the same body, `ReferenceSet.pos`, world frame = *global*):

- success: the head never drops below `fall_head_frac` x body height and the
  mean joint position error never exceeds 0.5 m (and the simulation stays
  stable) over the whole clip;
- E_mpjpe (mm): mean over frames and joints of the global joint position error,
  over the simulated frames (1 .. T-1; frame 0 is the reference state itself);
- E_vel (mm/frame), E_acc (mm/frame²): mean over frames and joints of the norm
  of the difference of the first / second frame differences of the joint
  positions, simulated vs reference, over the trajectory including frame 0;
- IV (litres): interpenetration volume of the reactor's and the actor's geoms
  (`eval.geometry`, the main table's code and units), every k-th simulated
  frame, frames without overlap counting 0.

Frame means are over all frames of the clips included (PHC concatenates
sequences). Conventions for failed episodes, both reported: "succ" = errors
over the successful clips only (PHC's convention, the table's main columns);
"all" = errors over every clip up to its end, falls included. Success and IV
are always over every clip.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from .. import axes
from ..data.clip import ACTOR, FPS, Clip, DataError, load_clips
from ..eval.geometry import IV_SAMPLES, interpenetration_volume, pose_geoms
from .env import EnvConfig, TrackingEnv
from .feasibility import OUTSIDE_MARGIN, reference_feasibility
from .reference import ReferenceSet, build_reference_set
from .spec import PolicySpec, load_spec

PD, PHC, OURS = "PD + assist", "PHC (no actor-aware terms)", "Ours (actor-aware)"
METHODS = (PD, PHC, OURS)  # the rows of the paper's Tab. 8
TEACHER = "Balance teacher (privileged, distillation source)"  # optional, after them
LOOKAHEAD = "Look-ahead teacher (privileged, roll-outs of the balance teacher)"  # optional, last
MAX_MEAN_ERROR = 0.5  # m: PHC's failure threshold on the mean joint position error
ERRORS = ("mpjpe_mm", "acc_mm", "vel_mm")


class PolicyError(ValueError):
    """A policy file that cannot be evaluated; the message names the file and the problem."""


@dataclass
class PolicyBudget:
    clips: int = 0  # the first N test clips (0 = all)
    assist: float = 1.0  # root assist of the PD row (the page's default)
    iv_every: int = 5  # interpenetration volume on every k-th simulated frame
    iv_samples: int = IV_SAMPLES
    envs: int = 16  # clips simulated side by side (sorted by length, so little is wasted)
    seed: int = 0  # IV's Monte Carlo points (one generator per clip)


# --- the actors of a row: zero actions or an ONNX policy ------------------------------------


Act = Callable[[np.ndarray], np.ndarray]  # (N, obs_dim) float32 -> (N, nu) actions
MakeAct = Callable[[TrackingEnv], Act]  # per batch of envs: the teacher reads the env's state, not the observation


def policy_spec(xml: Path, onnx_path: Path) -> PolicySpec:
    """The interface the policy was exported with: action scale, reference offsets and actor window from its
    policy.json sidecar where there is one (else this build's defaults); the body from `xml`."""
    sidecar = onnx_path.with_suffix(".json")
    if not sidecar.is_file():
        return load_spec(xml)
    try:
        d = json.loads(sidecar.read_text())
        obs, act = d["observation"], d["action"]
        # a sidecar from before the lead (2026-12-18) has no lead_max: its base is the reference itself; one from
        # before ref_offsets (2026-12-21) has ref_frames K: it observes t+1..t+K
        offsets = obs["ref_offsets"] if "ref_offsets" in obs else range(1, int(obs["ref_frames"]) + 1)
        spec = load_spec(xml, action_scale=float(act["scale"]), lead_max=float(act.get("lead_max", 0.0)),
                         ref_offsets=tuple(offsets), actor_window=int(obs["actor_window"]),
                         ref_leash=float(obs.get("ref_leash", {}).get("radius", 0.0)),
                         ref_leash_return=float(obs.get("ref_leash", {}).get("return_speed", 0.0)),
                         ref_leash_anchor=tuple(obs.get("ref_leash", {}).get("anchor", ["pelvis"])),
                         actor_reach=float(obs.get("actor_reach", {}).get("radius", 0.0)))
        size, actuators = int(obs["size"]), list(act["actuators"])
        kp, ctrl_range = np.asarray(act["kp"], float), np.asarray(act["ctrl_range"], float)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise PolicyError(f"{sidecar}: not a policy sidecar ({type(e).__name__}: {e})") from None
    if size != spec.obs_dim or actuators != list(spec.actuator_names):
        raise PolicyError(f"{sidecar}: observation size {size} / {len(actuators)} actuators do not match "
                          f"{xml.name} ({spec.obs_dim} / {len(spec.actuator_names)})")
    # the same actions are other torques under other gains (the page refuses such a policy too)
    if kp.shape != spec.kp.shape or not np.allclose(kp, spec.kp, rtol=1e-6):
        raise PolicyError(f"{sidecar}: trained under other PD gains than {xml.name}'s (retrain the policy)")
    if ctrl_range.shape != spec.ctrl_range.shape or not np.allclose(ctrl_range, spec.ctrl_range, rtol=1e-6):
        raise PolicyError(f"{sidecar}: trained with other ctrl ranges than {xml.name}'s (retrain the policy)")
    return spec


def onnx_policy(path: Path, spec: PolicySpec) -> Act:
    """Deterministic actions from policy.onnx (input "obs", raw observations; the normaliser is in the graph)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    try:
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own types for unreadable graphs
        raise PolicyError(f"{path}: not an ONNX model onnxruntime can load ({type(e).__name__}: {e})") from None
    inputs = {i.name: i for i in sess.get_inputs()}
    if "obs" not in inputs:
        raise PolicyError(f"{path}: no input named 'obs' (has {sorted(inputs)})")
    dims = inputs["obs"].shape
    if len(dims) != 2 or (isinstance(dims[1], int) and dims[1] != spec.obs_dim):
        raise PolicyError(f"{path}: input 'obs' has shape {dims}, the observation is (N, {spec.obs_dim})")
    batch_one = dims[0] == 1  # rsl-rl exports a fixed batch of 1
    nu = len(spec.actuator_names)
    try:
        (probe,) = sess.run(None, {"obs": np.zeros((1, spec.obs_dim), np.float32)})[:1]
    except Exception as e:
        raise PolicyError(f"{path}: does not run on a zero observation ({type(e).__name__}: {e})") from None
    if probe.shape != (1, nu):
        raise PolicyError(f"{path}: output has shape {probe.shape} for one observation, expected (1, {nu})")

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.ascontiguousarray(obs, np.float32)
        if batch_one:
            out = np.concatenate([sess.run(None, {"obs": obs[i : i + 1]})[0] for i in range(len(obs))])
        else:
            out = sess.run(None, {"obs": obs})[0]
        return out.astype(np.float64)

    return act


def zero_actions(spec: PolicySpec) -> Act:
    nu = len(spec.actuator_names)
    return lambda obs: np.zeros((len(obs), nu))


def teacher_actions(name: str) -> MakeAct:
    """The teacher row `name`'s controller, made per batch of envs."""
    from .lookahead import LookaheadTeacher
    from .teacher import BalanceTeacher

    make_teacher = {TEACHER: BalanceTeacher, LOOKAHEAD: LookaheadTeacher}[name]

    def make(env: TrackingEnv) -> Act:
        teacher = make_teacher(env)
        return lambda obs: teacher.actions()

    return make


def controller(name: str, path: Path | None, xml: Path) -> tuple[PolicySpec, MakeAct]:
    """A row's spec and actions, made per batch of envs: a teacher row by its name, the PD tracker (no path: zero
    residuals on the PD targets) or a policy.onnx with its sidecar."""
    if name in (TEACHER, LOOKAHEAD):
        return load_spec(xml), teacher_actions(name)
    spec = load_spec(xml) if path is None else policy_spec(xml, Path(path))
    act = zero_actions(spec) if path is None else onnx_policy(Path(path), spec)
    return spec, lambda env: act


# --- rollouts ------------------------------------------------------------------------------


def rollout(spec: PolicySpec, refs: ReferenceSet, make_act: MakeAct, assist: float, envs: int,
            actor_collisions: bool = False, shifts: np.ndarray | None = None,
            pushes: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """Every clip of refs tracked from its first frame to its end -> joint positions (T_c, 22, 3) per clip (MuJoCo
    world; frame 0 the start state) and whether MuJoCo reported an unstable step (bad qacc) in each.
    `make_act` gives the actions for each batch's env (a policy ignores the env: `lambda env: act`).
    `shifts` (clips, 3): each clip's body started that far off its reference, `pushes` (clips, 2): and sliding at
    that ground velocity (`TrackingEnv.start_at`)."""
    order = np.argsort(refs.lengths, kind="stable")
    trajs: list[np.ndarray | None] = [None] * refs.clips
    unstable = np.zeros(refs.clips, bool)
    for b in range(0, refs.clips, envs):
        batch = order[b : b + envs]
        env = TrackingEnv(spec, refs, EnvConfig(num_envs=len(batch), assist=assist, actor_noise=0.0, mismatch_prob=0.0,
                                                auto_reset=False, actor_collisions=actor_collisions))
        env.start_at(batch, None if shifts is None else shifts[batch], push=None if pushes is None else pushes[batch])
        act = make_act(env)
        length = int(refs.lengths[batch].max())
        pos = np.empty((len(batch), length) + refs.pos.shape[1:])
        pos[:, 0] = np.stack([d.xpos[env.body_ids] for d in env.datas])
        obs = env.observe()
        for t in range(1, length):
            obs = env.step(act(obs))[0]
            env.transitions.clear()  # AMP pairs: not needed here
            pos[:, t] = np.stack([d.xpos[env.body_ids] for d in env.datas])
        for k, c in enumerate(batch):
            trajs[c] = pos[k, : refs.lengths[c]]
            unstable[c] = env.datas[k].warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    return trajs, unstable


# --- metrics -----------------------------------------------------------------------------------


def iv_litres(reactor_mj: np.ndarray, reactor_height: float, actor_yup: np.ndarray, actor_height: float,
              frames: np.ndarray, rng: np.random.Generator, samples: int) -> list[float]:
    """Interpenetration volume (L) at the given frames: reactor joints (T, 22, 3) MuJoCo frame, actor Y-up."""
    g_r = pose_geoms(axes.from_mujoco(reactor_mj[frames]), reactor_height)
    g_a = pose_geoms(actor_yup[frames], actor_height)
    return [interpenetration_volume(g_a, g_r, t, rng, samples) * 1e3 for t in range(len(frames))]


def clip_metrics(sim: np.ndarray, ref: np.ndarray, head: int, ankles: list[int], fall_height: float,
                 unstable: bool) -> dict:
    """Success and error sums of one clip: sim/ref (T, 22, 3) MuJoCo frame, frame 0 the start state.

    At a failure it also gives how far the pelvis stands off its feet compared with the reference (horizontal
    error of pelvis minus mid-ankle, m): large for a body tipping over planted feet, about 0 for an upright
    one that walked off its path (both trip the 0.5 m criterion)."""
    err = np.linalg.norm(sim - ref, axis=-1)  # (T, 22) m
    mean_err = err.mean(1)
    finite = np.isfinite(sim).all((1, 2))
    fell = sim[:, head, 2] < fall_height
    lost = mean_err > MAX_MEAN_ERROR
    bad = ~finite | fell | lost
    fail = int(np.argmax(bad)) if bad.any() else None
    reason = None
    if fail is not None:
        reason = "non-finite" if not finite[fail] else "fell" if fell[fail] else "mean joint error > 0.5 m"
    if unstable and fail is None:
        reason = "unstable simulation (MuJoCo reset the state)"
    tilt = None
    if fail is not None and finite[fail]:
        def over(p: np.ndarray) -> np.ndarray:
            return p[fail, 0, :2] - p[fail, ankles, :2].mean(0)

        tilt = float(np.linalg.norm(over(sim) - over(ref)))
    vel = np.linalg.norm(np.diff(sim, axis=0) - np.diff(ref, axis=0), axis=-1).mean(1)
    acc = np.linalg.norm(np.diff(sim, 2, axis=0) - np.diff(ref, 2, axis=0), axis=-1).mean(1)
    return {
        "frames": len(sim), "success": reason is None, "failed_at_frame": fail, "failure": reason,
        "max_mean_joint_error_m": float(mean_err.max()), "pelvis_off_feet_at_failure_m": tilt,
        # sums (mm) and counts, so that aggregates are frame means over the included clips
        "sums": {"mpjpe_mm": float(mean_err[1:].sum() * 1e3), "vel_mm": float(vel.sum() * 1e3),
                 "acc_mm": float(acc.sum() * 1e3)},
        "counts": {"mpjpe_mm": len(sim) - 1, "vel_mm": len(vel), "acc_mm": len(acc)},
    }


def aggregate(rows: list[dict]) -> dict:
    def mean(keep: list[dict], k: str) -> float | None:
        n = sum(r["counts"][k] for r in keep)
        return sum(r["sums"][k] for r in keep) / n if n else None

    succ = [r for r in rows if r["success"]]
    return {
        "clips": len(rows), "successful_clips": len(succ), "success_rate": len(succ) / len(rows),
        "IV_litres": mean(rows, "IV_litres") or 0.0, "iv_frames": sum(r["counts"]["IV_litres"] for r in rows),
        "succ": {k: mean(succ, k) for k in ERRORS},
        "all": {k: mean(rows, k) for k in ERRORS},
        "failures": {why: sum(r["failure"] == why for r in rows) for why in sorted({r["failure"] for r in rows} - {None})},
        "median_pelvis_off_feet_at_failure_m": float(np.median(tilts)) if (tilts := [
            r["pelvis_off_feet_at_failure_m"] for r in rows if r["pelvis_off_feet_at_failure_m"] is not None]) else None,
        # how much of each group's references the floor cannot give (feasibility.py): a tracker's ceiling
        "reference_frames_cop_outside": {
            group: float(np.mean([r["frames_cop_outside"] for r in keep])) if keep else None
            for group, keep in (("tracked", succ), ("failed", [r for r in rows if not r["success"]]))
        },
        "success_on_feasible_clips": float(np.mean([r["success"] for r in feasible])) if (feasible := [
            r for r in rows if r["frames_cop_outside"] == 0.0]) else None,
    }


def score(trajs: list[np.ndarray], unstable: np.ndarray, refs: ReferenceSet, clips: list[Clip], spec: PolicySpec,
          env_cfg: EnvConfig, budget: PolicyBudget, head: int, feasibility: list[dict]) -> list[dict]:
    rows, ankles = [], [spec.joint_names.index(f"{side}_ankle") for side in ("left", "right")]
    for c, (sim, clip) in enumerate(zip(trajs, clips)):
        s, n = refs.starts[c], refs.lengths[c]
        r = clip_metrics(sim, refs.pos[s : s + n], head, ankles, env_cfg.fall_head_frac * spec.height, bool(unstable[c]))
        frames = np.arange(1, n, budget.iv_every)
        rng = np.random.default_rng([budget.seed, c])  # per clip: rows do not depend on batching or order
        iv = iv_litres(sim, spec.height, clip.positions[:, ACTOR], clip.heights[ACTOR], frames, rng, budget.iv_samples)
        r["sums"]["IV_litres"], r["counts"]["IV_litres"] = float(sum(iv)), len(iv)
        means = {k: r["sums"][k] / r["counts"][k] if r["counts"][k] else None for k in r["sums"]}
        rows.append({"clip": c, "kind": clip.kind, **means, **r, **feasibility[c]})
    return rows


def shown(path) -> str:
    """A path as the table prints it: relative to the repository where it lies inside it."""
    from ..cli import REPO_ROOT

    p = Path(path).resolve()
    return str(p.relative_to(REPO_ROOT)) if p.is_relative_to(REPO_ROOT) else str(path)


# --- the table ---------------------------------------------------------------------------------


def evaluate_policies(test_path: Path, xml: Path, methods: dict[str, Path | None], budget: PolicyBudget,
                      out_json: Path | None = None, log=print) -> dict:
    """methods: row name -> ONNX path (None for the PD and teacher rows); rows in METHODS order. -> the JSON result."""
    t0 = time.perf_counter()
    all_clips = load_clips(test_path)
    clips = all_clips[: budget.clips] if budget.clips else all_clips
    if not clips:
        raise DataError(f"{test_path}: no clips")
    if any(c.angles is None for c in clips):
        raise DataError(f"{test_path}: clips without joint angles cannot be tracking references")
    base = load_spec(xml)
    model = mujoco.MjModel.from_xml_path(base.xml_path)
    refs = build_reference_set(model, base, clips)
    head = base.joint_names.index("head")
    env_cfg = EnvConfig()
    feasibility = reference_feasibility(model, refs, FPS)
    log(f"{len(clips)} clips, {int(refs.lengths.sum())} frames ({time.perf_counter() - t0:.0f} s to prepare); the "
        f"references ask for a centre of pressure > {100 * OUTSIDE_MARGIN:.0f} cm outside the feet in "
        f"{np.mean([f['frames_cop_outside'] for f in feasibility]):.1%} of frames (per-clip mean)")

    ref_iv = []
    for c, clip in enumerate(clips):
        s, n = refs.starts[c], refs.lengths[c]
        ref_iv += iv_litres(refs.pos[s : s + n], base.height, clip.positions[:, ACTOR], clip.heights[ACTOR],
                            np.arange(1, n, budget.iv_every), np.random.default_rng([budget.seed, c]), budget.iv_samples)

    rows = []
    for name in METHODS + (TEACHER, LOOKAHEAD):
        if name not in methods:
            continue
        path = methods[name]
        assist = budget.assist if name == PD else 0.0
        row = {"method": name, "assist": assist, "policy": None if path is None else str(path)}
        if path is not None and not Path(path).is_file():
            rows.append({**row, "note": f"not available (no {shown(path)})", "metrics": None})
            log(f"{name}: not available (no {shown(path)})")
            continue
        t1 = time.perf_counter()
        spec, make_act = controller(name, path, xml)
        trajs, unstable = rollout(spec, refs, make_act, assist, budget.envs)
        per_clip = score(trajs, unstable, refs, clips, spec, env_cfg, budget, head, feasibility)
        seconds = time.perf_counter() - t1
        rows.append({**row, "metrics": aggregate(per_clip), "seconds": round(seconds, 1), "per_clip": per_clip})
        m = rows[-1]["metrics"]
        tilt, out = m["median_pelvis_off_feet_at_failure_m"], m["reference_frames_cop_outside"]
        log(f"{name}: success {m['success_rate']:.1%}, E_mpjpe(all) {m['all']['mpjpe_mm']:.1f} mm, "
            f"IV {m['IV_litres']:.3f} L ({seconds:.0f} s)"
            + ("" if tilt is None else f"; at a failure the pelvis is {tilt:.2f} m off its feet (median)")
            + ("" if out["failed"] is None or out["tracked"] is None else
               f"; the floor cannot give {out['failed']:.1%} of the failed clips' frames, {out['tracked']:.1%} of the "
               f"tracked ones'"))
    meta = {
        "test": str(test_path), "test_clips": len(clips), "test_clips_in_split": len(all_clips),
        "frames": int(refs.lengths.sum()), "model": str(xml), "budget": asdict(budget),
        "assist": {r["method"]: r["assist"] for r in rows},
        "reactor_actor_collisions": "disabled (as in the paper: otherwise IV is about 0 by construction)",
        "y_real": "the clip's own actor, no capture noise, no mismatch",
        "success": f"head never below {env_cfg.fall_head_frac} x body height, mean joint error never above "
                   f"{MAX_MEAN_ERROR} m, stable simulation; episodes are not reset and run to the clip end",
        "errors": "global joint positions of the simulated body vs the reference on the same body (mm, frame means); "
                  "succ = successful clips only (PHC), all = every clip to its end",
        "reference_IV_litres": float(np.mean(ref_iv)) if ref_iv else 0.0,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    result = {"meta": meta, "rows": rows}
    if out_json is not None:
        out_json.parent.mkdir(parents=True, exist_ok=True)
        out_json.write_text(json.dumps(result, indent=1) + "\n")
    return result


COLUMNS = [("IV_litres", "IV ↓ (L)", 3), ("success_rate", "Succ ↑", None), ("succ.mpjpe_mm", "E_mpjpe ↓ (mm)", 1),
           ("succ.acc_mm", "E_acc ↓ (mm/frame²)", 2), ("succ.vel_mm", "E_vel ↓ (mm/frame)", 2),
           ("all.mpjpe_mm", "E_mpjpe, all ↓", 1), ("all.acc_mm", "E_acc, all ↓", 2), ("all.vel_mm", "E_vel, all ↓", 2)]


def _cell(m: dict, key: str, digits: int | None) -> str:
    v = m
    for part in key.split("."):
        v = v[part]
    if v is None:
        return "–"
    return f"{100 * v:.1f} %" if digits is None else f"{v:.{digits}f}"


def markdown_table(rows: list[dict]) -> str:
    lines = ["| Method | Root assist | " + " | ".join(c[1] for c in COLUMNS) + " |",
             "|---|---:|" + "---:|" * len(COLUMNS)]
    for r in rows:
        if r["metrics"] is None:
            lines.append(f"| {r['method']} | {r['assist']:g} | {r['note']} |" + " |" * (len(COLUMNS) - 1))
        else:
            cells = " | ".join(_cell(r["metrics"], k, d) for k, _, d in COLUMNS)
            lines.append(f"| {r['method']} | {r['assist']:g} | {cells} |")
    return "\n".join(lines) + "\n"


def describe(result: dict, command: str) -> str:
    """The lines above the table in docs/results.md."""
    meta = result["meta"]
    timed = "; ".join(f"{r['method']} {r['seconds']:.0f} s" for r in result["rows"] if r.get("seconds") is not None)
    return (
        f"Produced by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: the first "
        f"{meta['test_clips']} of the {meta['test_clips_in_split']} test clips ({meta['test']}, {meta['frames']} frames), "
        f"each tracked from its first frame to its end with the clip's own actor as y_real (no capture noise, no "
        f"mismatch). Root assist: {meta['budget']['assist']:g} for the PD row, 0 for the policies. "
        f"**Reactor–actor collisions are disabled** in the simulation (as in the paper; otherwise the actor's bodies "
        f"push the reactor away and IV is about 0 by construction). The reference motions' own IV with the actor (the "
        f"references posed on the simulated body): "
        f"{meta['reference_IV_litres']:.3f} L. {meta['seconds']:.0f} s on this machine ({timed}).\n\n"
        f"Succ: never fell (head below {EnvConfig.fall_head_frac} × body height) and the mean joint error never above "
        f"{MAX_MEAN_ERROR} m; episodes are not reset. E_mpjpe is the **global** joint position error; E_acc / E_vel the "
        f"error of the joints' second / first frame differences. E_* columns: over the successful clips (PHC's "
        f"convention); \"all\": over every clip to its end, falls included. IV: every {meta['budget']['iv_every']}th "
        f"frame of every clip.\n\n"
        + feasibility_line(result)
    )


def feasibility_line(result: dict) -> str:
    """Success on the clips whose references the floor can give throughout (feasibility.py), per row."""
    rows = [r for r in result["rows"] if r.get("metrics") and r["metrics"].get("success_on_feasible_clips") is not None]
    if not rows:
        return ""
    clips = [c for c in rows[0]["per_clip"] if c["frames_cop_outside"] == 0.0]
    return (f"Feasible references: in {len(clips)} of the {len(rows[0]['per_clip'])} clips the reference never asks the "
            f"floor for a centre of pressure more than {100 * OUTSIDE_MARGIN:.0f} cm outside the feet (inverse dynamics, "
            f"`policy/feasibility.py`); the rest ask for it at lift-off and landing. Success on those clips: "
            + "; ".join(f"{r['method']} {r['metrics']['success_on_feasible_clips']:.1%}" for r in rows) + ".\n\n")


# --- planner + policy: the main table's physics rows -------------------------------------------


def physics_reactors(clips: list[Clip], reactors: list[np.ndarray], policy_path: Path, envs: int = 16,
                     xml: Path | None = None) -> tuple[list[np.ndarray], list[bool], float]:
    """Kinematic reactors (T, 22, 3) Y-up, one per clip, tracked in MuJoCo by the policy (no assist, actor
    collisions on: this is the page's physics) -> the simulated reactor joints (Y-up, on the sim body),
    whether each stayed up, and the sim body's height."""
    from ..cli import MODELS_DIR
    from .rollouts import reference_clip

    xml = Path(xml or MODELS_DIR / "humanoid.xml")
    spec = policy_spec(xml, policy_path)
    act = onnx_policy(policy_path, spec)
    refs_clips = [reference_clip(c, r, None, "planner")[0] for c, r in zip(clips, reactors)]
    refs = build_reference_set(mujoco.MjModel.from_xml_path(str(xml)), spec, refs_clips)
    trajs, unstable = rollout(spec, refs, lambda env: act, 0.0, envs, actor_collisions=True)
    head, fall = spec.joint_names.index("head"), EnvConfig.fall_head_frac * spec.height
    up = [bool(not u and (t[:, head, 2] >= fall).all()) for t, u in zip(trajs, unstable)]
    return [axes.from_mujoco(t).astype(np.float32) for t in trajs], up, spec.height
