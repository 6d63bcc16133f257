"""Writes humanoid.xml (MJCF) and skeleton.json from the anthropometric source.

The MJCF holds both people: the reactor as an articulated, actuated body tree,
and the actor as kinematic (mocap) bodies with the same collision geoms, so the
two touch for real. The reactor collides with the floor and the actor, never
with itself; the actor collides only with the reactor (_collision_bits).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import axes
from . import anthropometry as A
from .skeleton import make_skeleton

SKELETON_VERSION = 1
ACTOR_PREFIX = "actor_"
AXIS_NAMES = ("x", "y", "z")
_YUP_AXES = np.eye(3)
ARM_SEGMENTS = ("collar", "shoulder", "elbow", "wrist", "hand")


def _collision_bits(body: str, person: str, arms_meet: bool) -> tuple[int, int]:
    """(contype, conaffinity) of a body's geoms: MuJoCo collides two geoms when one's contype shares a bit with the
    other's conaffinity. Bits: floor 1, reactor 2, actor 4; with arms_meet False, the arms get their own (reactor 8,
    actor 16) so that the mocap actor's arm, infinitely strong, cannot close on the reactor's and tow it
    (docs/policy/README.md, sessions 37-38), while each still pushes on the other's torso, head and legs."""
    arm = not arms_meet and body.split("_", 1)[-1] in ARM_SEGMENTS
    if person == "reactor":
        return (8, 1) if arm else (2, 1 | 4)
    return (16, 2) if arm else (4, 2 if arms_meet else 2 | 8)


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.atleast_1d(v))


def _body_children() -> dict[str, list[str]]:
    ch: dict[str, list[str]] = {n: [] for n in A.JOINT_NAMES}
    for j, p in enumerate(A.PARENTS):
        if p >= 0:
            ch[A.JOINT_NAMES[p]].append(A.JOINT_NAMES[j])
    for hand, wrist in A.HANDS.items():
        ch[wrist].append(hand)
        ch[hand] = []
    return ch


def geom_specs(body: str, height: float) -> list[dict]:
    """Geoms of one body in its rest frame, Y-up, metres, with the body's share of mass."""
    geoms = A.geoms_fraction(body)
    mass = A.mass_fraction(body) * A.body_mass(height) / len(geoms)
    out = []
    for k, g in enumerate(geoms):
        kind = g[0]
        spec: dict = {"name": f"{body}_{k}", "type": kind, "mass": mass}
        if kind == "capsule":
            spec["from"] = (np.array(g[1]) * height).tolist()
            spec["to"] = (np.array(g[2]) * height).tolist()
            spec["radius"] = g[3] * height
        elif kind == "box":
            spec["pos"] = (np.array(g[1]) * height).tolist()
            spec["size"] = (np.array(g[2]) * height).tolist()
        else:
            spec["pos"] = (np.array(g[1]) * height).tolist()
            spec["radius"] = g[2] * height
        out.append(spec)
    return out


def _geom_xml(spec: dict, name: str, contype: int, conaffinity: int, rgba: str) -> str:
    common = f'name="{name}" contype="{contype}" conaffinity="{conaffinity}" rgba="{rgba}"'
    if spec["type"] == "capsule":
        ft = np.concatenate([axes.to_mujoco(spec["from"]), axes.to_mujoco(spec["to"])])
        return f'<geom type="capsule" fromto="{_f(ft)}" size="{spec["radius"]:.6g}" mass="{spec["mass"]:.6g}" {common}/>'
    if spec["type"] == "box":
        size = np.abs(axes.to_mujoco(spec["size"]))
        return f'<geom type="box" pos="{_f(axes.to_mujoco(spec["pos"]))}" size="{_f(size)}" mass="{spec["mass"]:.6g}" {common}/>'
    return f'<geom type="sphere" pos="{_f(axes.to_mujoco(spec["pos"]))}" size="{spec["radius"]:.6g}" mass="{spec["mass"]:.6g}" {common}/>'


def _body_offset(body: str, height: float) -> np.ndarray:
    """Rest position of a body's origin relative to its parent body, Y-up."""
    skel = make_skeleton(height)
    if body in A.HANDS:
        return np.zeros(3)
    return skel.offsets[skel.index(body)]


def build_mjcf(height: float = A.DEFAULT_HEIGHT, arms_meet: bool = True) -> str:
    skel = make_skeleton(height)
    children = _body_children()
    reactor_rgba, actor_rgba = "0.85 0.45 0.2 1", "0.25 0.55 0.85 1"
    lines: list[str] = []

    def reactor_body(name: str, depth: int) -> None:
        ind = "  " * depth
        pos = axes.to_mujoco(_body_offset(name, height))
        lines.append(f'{ind}<body name="{name}" pos="{_f(pos)}">')
        if name == "pelvis":
            lines.append(f'{ind}  <freejoint name="root"/>')
        elif name not in A.HANDS:
            lim = skel.limits[skel.index(name)]
            _, kd, _ = A.gains(name, height)  # joint damping is the D of PD: implicit in MuJoCo, stable at stiff gains
            for a, ax in enumerate(AXIS_NAMES):
                lines.append(
                    f'{ind}  <joint name="{name}_{ax}" axis="{_f(axes.to_mujoco(_YUP_AXES[a]))}" '
                    f'range="{_f(lim[a])}" damping="{kd:.6g}"/>'
                )
        for spec in geom_specs(name, height):
            lines.append(ind + "  " + _geom_xml(spec, spec["name"], *_collision_bits(name, "reactor", arms_meet), reactor_rgba))
        if name in A.KEY_JOINTS["interaction_field"] or name in A.HANDS:
            lines.append(f'{ind}  <site name="{name}_site" size="0.01"/>')
        for c in children[name]:
            reactor_body(c, depth + 1)
        lines.append(f"{ind}</body>")

    actor_lines: list[str] = []
    rest_abs = {n: skel.rest[i] for i, n in enumerate(skel.names)}
    for hand, wrist in A.HANDS.items():
        rest_abs[hand] = rest_abs[wrist]
    for name in list(A.JOINT_NAMES) + list(A.HANDS):
        # Actor bodies start 1.5 m in front of the reactor, facing it (rotated 180 deg about up).
        p = rest_abs[name] * np.array([-1.0, 1.0, -1.0]) + np.array([0.0, 0.0, 1.5])
        actor_lines.append(
            f'    <body name="{ACTOR_PREFIX}{name}" mocap="true" pos="{_f(axes.to_mujoco(p))}" quat="0 0 0 1">'
        )
        for spec in geom_specs(name, height):
            actor_lines.append("      " + _geom_xml(spec, ACTOR_PREFIX + spec["name"],
                                               *_collision_bits(name, "actor", arms_meet), actor_rgba))
        actor_lines.append("    </body>")

    actuators = []
    for j, name in enumerate(A.JOINT_NAMES[1:], start=1):
        kp, kd, fmax = A.gains(name, height)
        lim = skel.limits[j]
        for a, ax in enumerate(AXIS_NAMES):
            actuators.append(
                f'    <position name="{name}_{ax}" joint="{name}_{ax}" kp="{kp:.6g}" ctrlrange="{_f(lim[a])}" '
                f'forcerange="{-fmax:.6g} {fmax:.6g}"/>'
            )
    xml = [
        "<!-- Generated by `humanx body` from training/humanx/body/anthropometry.py. Do not edit. -->",
        f'<mujoco model="humanx_two_person_h{height:.2f}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{A.SIM_TIMESTEP:.9g}" integrator="implicitfast"/>',
        "  <default>",
        f'    <joint type="hinge" armature="{A.ARMATURE}" limited="true"/>',
        f'    <geom condim="3" friction="{A.FRICTION} 0.01 0.001" solref="0.01 1"/>',
        '    <position forcelimited="true" ctrllimited="true"/>',
        "  </default>",
        "  <visual><global offwidth=\"640\" offheight=\"480\"/></visual>",
        "  <worldbody>",
        '    <geom name="floor" type="plane" size="20 20 0.1" rgba="0.8 0.8 0.8 1" contype="1" conaffinity="2"/>',
        '    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true"/>',
    ]
    reactor_body("pelvis", 2)
    # The root's offset is its absolute rest position, so the pelvis starts standing on the floor.
    xml += lines + actor_lines + ["  </worldbody>", "  <actuator>"] + actuators + ["  </actuator>", "</mujoco>", ""]
    return "\n".join(xml)


def build_skeleton_json(height: float = A.DEFAULT_HEIGHT) -> dict:
    skel = make_skeleton(height)
    joints = []
    for j, name in enumerate(skel.names):
        entry = {
            "name": name,
            "parent": int(skel.parents[j]),
            "offset": skel.offsets[j].tolist(),
            "rest": skel.rest[j].tolist(),
            "body": name,
            "actor_body": ACTOR_PREFIX + name,
        }
        if j > 0:
            kp, kd, fmax = A.gains(name, height)
            entry["dofs"] = [f"{name}_{ax}" for ax in AXIS_NAMES]
            entry["limits"] = skel.limits[j].tolist()
            entry["default"] = skel.default_pose[j].tolist()
            entry["kp"], entry["kd"], entry["max_torque"] = kp, kd, fmax
        joints.append(entry)
    return {
        "version": SKELETON_VERSION,
        "generator": "humanx body (training/humanx/body/anthropometry.py)",
        "height": height,
        "mass": A.body_mass(height),
        "fps": 30,
        "sim_timestep": A.SIM_TIMESTEP,
        "frame": {"up": "+y", "forward": "+z", "left": "+x", "mujoco_from_yup": axes.MJ_FROM_YUP.tolist()},
        "euler_order": "xyz (R = Rx @ Ry @ Rz, hinges applied in this order)",
        "joints": joints,
        "hands": {h: {"parent": w, "body": h, "actor_body": ACTOR_PREFIX + h} for h, w in A.HANDS.items()},
        "key_joints": A.KEY_JOINTS,
        "actor_prefix": ACTOR_PREFIX,
        "collision_bits": {"floor": 1, "reactor": 2, "actor": 4},
    }


def write_model_files(out_dir: Path, height: float = A.DEFAULT_HEIGHT, arms_meet: bool = True) -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    xml_path, json_path = out_dir / "humanoid.xml", out_dir / "skeleton.json"
    xml_path.write_text(build_mjcf(height, arms_meet))
    json_path.write_text(json.dumps(build_skeleton_json(height), indent=1) + "\n")
    return xml_path, json_path


