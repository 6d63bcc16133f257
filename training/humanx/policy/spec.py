"""The tracking policy's interface: the one description that Python and the browser share.

Everything here is read from the generated model files (humanoid.xml for the
sim timestep, PD gains and control ranges; skeleton.json for the frame rate,
joints, standing pose and key joints) or is a policy design choice stated once
below. `spec_to_json` writes it into policy.json so the browser builds the same
observation and applies actions the same way.

Conventions (MuJoCo Z-up, the policy's frame):
- the *heading frame* is the world rotated by the reactor pelvis' yaw, with its
  origin at the pelvis; "local" vectors are expressed in it, so the observation
  does not change when the whole scene turns about the vertical or moves;
- action a (one number per actuator) is a PD target offset from the reference's own
  joint angles at the next frame (the target the plain PD tracker would use; the
  standing pose when there is no reference): ctrl = clip(base + action_scale * a,
  ctrl_range). A zero action is the PD tracker, so the policy learns corrections
  (balance, contact) instead of the whole motion: on a 2-core CPU that is the
  difference between a few hours and days of PPO.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

SPEC_VERSION = 1
ACTION_SCALE = 0.5  # rad per unit action (a residual on the reference's targets)
# rad: the PD target leads the reference by kd/kp times its velocity, at most this much (0: no lead). Position
# servos with joint damping brake on q-dot, so a moving reference is followed kd/kp late; the lead makes the
# torque kp (q_ref - q) + kd (q-dot_ref - q-dot). The teacher had it as a feed-forward torque the student could not
# see (student MSE to the teacher 50x higher, 43.7 % of the test clips); in the base it is the same for both.
LEAD_MAX = 0.5
REF_OFFSETS = (1, 2, 3)  # control steps ahead at which the reactor reference x̂ is observed (t+k for each k)
ACTOR_WINDOW = 4  # recent frames of ŷ and y_real observed; also T of Eq. 11
FALL_HEAD_FRAC = 0.6  # fallen: head below this fraction of body height (training ends the episode, the page stands it up)


@dataclass(frozen=True)
class PolicySpec:
    xml_path: str
    skeleton_path: str
    fps: int
    sim_timestep: float
    substeps: int
    height: float
    joint_names: tuple[str, ...]  # the 22 motion joints, each the origin of the MJCF body of that name
    actuator_names: tuple[str, ...]
    kp: np.ndarray  # (nu,) position-actuator stiffness, from the MJCF
    kd: np.ndarray  # (nu,) joint damping of the actuated dof, from the MJCF
    ctrl_range: np.ndarray  # (nu, 2)
    force_range: np.ndarray  # (nu, 2)
    default_target: np.ndarray  # (nu,) standing pose, from skeleton.json
    action_scale: float
    lead_max: float  # rad, cap of the PD target's lead on the reference (0: the base is the reference itself)
    ref_offsets: tuple[int, ...]
    actor_window: int
    actor_key_joints: tuple[str, ...]  # joints of ŷ / y_real observed (the interaction-field set)
    obs_layout: tuple[tuple[str, tuple[int, ...]], ...]  # (name, shape) in order
    slices: dict[str, slice] = field(default_factory=dict)
    # The reference as observed is moved over the floor so that its anchor (the mean of ref_leash_anchor's joints)
    # stays within ref_leash m of the body's (0: off), and the move shrinks back by ref_leash_return m/s: a body a few
    # cm off a still plan is then asked to stand where it is and come back slowly, not to step back at once
    # (docs/policy/README.md, session 28). Anchored on the ankles, a body that leans back over planted feet still
    # sees the reference's pelvis ahead of its own; anchored on the pelvis the lean dragged the reference back with
    # it (session 31).
    ref_leash: float = 0.0
    ref_leash_return: float = 0.0
    ref_leash_anchor: tuple[str, ...] = ("pelvis",)
    # Both actor windows (ŷ, y_real) are observed moved over the floor so that the captured actor's newest key-joint
    # centroid is at most actor_reach m from the reactor's pelvis (0: off). The training clips never put the actor
    # 4 m away; a person who walks off across the room is then seen at the edge of what the policy knows.
    actor_reach: float = 0.0

    @property
    def obs_dim(self) -> int:
        return max(s.stop for s in self.slices.values())

    @property
    def self_dim(self) -> int:
        """Size of the reactor's own-state block (the first entries; also the AMP state)."""
        return self.slices["body_angvel"].stop

    def pd_base(self, q_next: np.ndarray, q_after: np.ndarray) -> np.ndarray:
        """The PD targets the actions are residuals on (..., nu): the reference's joint angles at the next control
        step, led by kd/kp times the reference's velocity out of it, toward the frame after (capped at lead_max)."""
        if not self.lead_max:
            return q_next
        lead = (self.kd / self.kp) * (q_after - q_next) * self.fps
        return q_next + np.clip(lead, -self.lead_max, self.lead_max)

    def actions_to_ctrl(self, actions: np.ndarray, base: np.ndarray) -> np.ndarray:
        """PD targets from actions (..., nu) around `base` (..., nu): `pd_base` of the reference."""
        ctrl = base + self.action_scale * np.asarray(actions, dtype=np.float64)
        return np.clip(ctrl, self.ctrl_range[:, 0], self.ctrl_range[:, 1])


def _layout(n_joints: int, ref_offsets: tuple[int, ...], actor_window: int, n_key: int) -> tuple:
    return (
        ("root_height", (1,)),  # pelvis height above the floor, m
        ("body_pos", (n_joints - 1, 3)),  # joints 1.. relative to the pelvis, local
        ("body_rot", (n_joints, 6)),  # local rotation of each joint's body: first two matrix columns (Zhou et al. 6D)
        ("body_vel", (n_joints, 3)),  # linear velocity of each body origin, local, m/s
        ("body_angvel", (n_joints, 3)),  # angular velocity, local, rad/s
        ("ref_pos", (len(ref_offsets), n_joints, 3)),  # x̂ joints at t+k, k in ref_offsets, relative to the pelvis, local
        ("actor_plan", (actor_window, n_key, 3)),  # ŷ key joints at t-T+1..t relative to the pelvis, local
        ("actor_real", (actor_window, n_key, 3)),  # y_real key joints at the same frames, local
    )


def load_spec(
    xml_path: Path,
    skeleton_path: Path | None = None,
    action_scale: float = ACTION_SCALE,
    lead_max: float = LEAD_MAX,
    ref_offsets: tuple[int, ...] = REF_OFFSETS,
    actor_window: int = ACTOR_WINDOW,
    ref_leash: float = 0.0,
    ref_leash_return: float = 0.0,
    actor_reach: float = 0.0,
    ref_leash_anchor: tuple[str, ...] = ("pelvis",),
) -> PolicySpec:
    xml_path = Path(xml_path)
    skeleton_path = Path(skeleton_path) if skeleton_path else xml_path.with_name("skeleton.json")
    for p in (xml_path, skeleton_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such file (generate it with `humanx body`)")
    skel = json.loads(skeleton_path.read_text())
    model = mujoco.MjModel.from_xml_path(str(xml_path))

    fps = int(skel["fps"])
    dt = float(model.opt.timestep)
    substeps = round(1.0 / (fps * dt))
    if abs(substeps * dt * fps - 1.0) > 1e-6:
        raise ValueError(f"{xml_path}: timestep {dt} does not divide the {fps} Hz control period")

    default_by_dof = {}
    for j in skel["joints"]:
        for dof, v in zip(j.get("dofs", []), j.get("default", [])):
            default_by_dof[dof] = v
    names, kp, kd, default = [], [], [], []
    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_biasprm[a, 1] != -model.actuator_gainprm[a, 0]:
            raise ValueError(f"{xml_path}: actuator {model.actuator(a).name} is not a joint position servo")
        name = model.actuator(a).name
        jnt = model.actuator_trnid[a, 0]
        if name not in default_by_dof:
            raise ValueError(f"{skeleton_path}: no standing pose for actuated dof {name}")
        names.append(name)
        kp.append(model.actuator_gainprm[a, 0])
        kd.append(model.dof_damping[model.jnt_dofadr[jnt]])
        default.append(default_by_dof[name])

    joint_names = tuple(j["name"] for j in skel["joints"])
    key = tuple(skel["key_joints"]["interaction_field"])
    ref_offsets = tuple(int(k) for k in ref_offsets)
    if not ref_offsets or any(k < 1 for k in ref_offsets) or list(ref_offsets) != sorted(set(ref_offsets)):
        raise ValueError(f"ref_offsets {list(ref_offsets)}: need increasing control steps >= 1")
    leash_json(ref_leash, ref_leash_return, ref_leash_anchor, joint_names)  # rejects negative ones, unknown joints
    reach_json(actor_reach)
    layout = _layout(len(joint_names), ref_offsets, actor_window, len(key))
    slices, start = {}, 0
    for name, shape in layout:
        n = int(np.prod(shape))
        slices[name] = slice(start, start + n)
        start += n
    return PolicySpec(
        xml_path=str(xml_path),
        skeleton_path=str(skeleton_path),
        fps=fps,
        sim_timestep=dt,
        substeps=substeps,
        height=float(skel["height"]),
        joint_names=joint_names,
        actuator_names=tuple(names),
        kp=np.array(kp),
        kd=np.array(kd),
        ctrl_range=model.actuator_ctrlrange.copy(),
        force_range=model.actuator_forcerange.copy(),
        default_target=np.array(default),
        action_scale=float(action_scale),
        lead_max=float(lead_max),
        ref_offsets=ref_offsets,
        actor_window=actor_window,
        actor_key_joints=key,
        obs_layout=layout,
        slices=slices,
        ref_leash=float(ref_leash),
        ref_leash_return=float(ref_leash_return),
        ref_leash_anchor=tuple(ref_leash_anchor),
        actor_reach=float(actor_reach),
    )


def leash_json(radius: float, return_speed: float, anchor: tuple[str, ...] = ("pelvis",),
               joints: tuple[str, ...] | None = None) -> dict:
    """policy.json's observation.ref_leash (PolicySpec.ref_leash): the rule both sides run, its two numbers and the
    joints it measures (checked against `joints` where given)."""
    if not (radius >= 0 and return_speed >= 0):
        raise ValueError(f"ref_leash radius {radius} m, return speed {return_speed} m/s: need both >= 0")
    if not anchor or (joints is not None and any(j not in joints for j in anchor)):
        raise ValueError(f"ref_leash anchor {list(anchor)}: need one or more of the skeleton's joints")
    return {
        "meaning": "a pose's anchor = the mean over the floor (x, y) of its `anchor` joints; each control step, shift "
                   "-> shift moved toward 0 by at most return_speed / control_hz, then shortened to k * shift, k = "
                   "clip(e . shift / |shift|^2, 0, 1) with e = body anchor - reference anchor (never past the body), "
                   "then dragged so that |body anchor - (reference anchor + shift)| <= radius; each ref_pos frame is "
                   "observed with its own k * shift added (e from that frame's anchor); shift = 0 at each (re)start; "
                   "radius 0: off",
        "radius": float(radius),
        "return_speed": float(return_speed),
        "anchor": list(anchor),
    }


def reach_json(radius: float) -> dict:
    """policy.json's observation.actor_reach (PolicySpec.actor_reach): the rule both sides run, and its number."""
    if not radius >= 0:
        raise ValueError(f"actor_reach {radius} m: need >= 0")
    return {
        "meaning": "actor_plan and actor_real are observed moved over the floor (x, y) by one vector m = d * (1 - "
                   "radius / |d|) where |d| > radius (else 0), d = the mean of actor_real's key joints at t minus the "
                   "reactor's pelvis; radius 0: off",
        "radius": float(radius),
    }


def spec_to_json(spec: PolicySpec) -> dict:
    """The policy.json sidecar (without the training record, which `export` adds)."""
    return {
        "version": SPEC_VERSION,
        "model": Path(spec.xml_path).name,
        "control_hz": spec.fps,
        "sim_timestep": spec.sim_timestep,
        "substeps": spec.substeps,
        "frame": "MuJoCo Z-up; local = pelvis heading frame (yaw only), origin at the pelvis",
        "action": {
            "meaning": "ctrl = clip(base + scale * action, ctrl_range), position-actuator targets (rad); base = the "
                       "reference's joint angles q at the next control step plus clip(kd / kp * (q_after - q) * control_hz, "
                       "+-lead_max), q_after the reference's angles one step later (= q at its end); default_target "
                       "when there is no reference",
            "scale": spec.action_scale,
            "lead_max": spec.lead_max,
            "actuators": list(spec.actuator_names),
            "default_target": spec.default_target.tolist(),
            "ctrl_range": spec.ctrl_range.tolist(),
            "kp": spec.kp.tolist(),
            "kd": spec.kd.tolist(),
            "force_range": spec.force_range.tolist(),
        },
        "fall_head_fraction": FALL_HEAD_FRAC,
        "height": spec.height,
        "observation": {
            "size": spec.obs_dim,
            "joints": list(spec.joint_names),
            "actor_key_joints": list(spec.actor_key_joints),
            "ref_offsets": list(spec.ref_offsets),
            "actor_window": spec.actor_window,
            "ref_leash": leash_json(spec.ref_leash, spec.ref_leash_return, spec.ref_leash_anchor),
            "actor_reach": reach_json(spec.actor_reach),
            "normalisation": "inside policy.onnx: feed raw observations",
            "heading": "yaw of the pelvis body's x axis; local = rotate by -yaw about z, origin at the pelvis",
            "rotation_6d": "columns 0 then 1 of each body's rotation matrix in the heading frame (x0 y0 z0 x1 y1 z1)",
            "velocities": "cvel (world) moved from the pelvis subtree_com to each body origin, then into the heading frame",
            "frames": "ref_pos: x̂ at t+k for each k of ref_offsets (control steps); actor_plan/actor_real: ŷ/y_real at t-T+1..t, oldest first",
            "layout": [
                {"name": n, "shape": list(s), "start": spec.slices[n].start, "stop": spec.slices[n].stop}
                for n, s in spec.obs_layout
            ],
        },
    }
