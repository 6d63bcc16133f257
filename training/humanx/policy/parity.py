"""The Python side of the Python MuJoCo <-> MuJoCo WASM parity check (issue 5).

Python MuJoCo (the training env's engine) steps humanoid.xml from one state of a
procedural clip under a fixed action sequence for 300 control steps, as
`TrackingEnv.step` does without root assist: ctrl = the policy spec's action
mapping, held for `spec.substeps` physics steps, the actor's mocap bodies set
before each control step. The fixture stores the start state, the actions, the
actor poses, the spec's action block (what policy.json gives the browser) and
the qpos after every control step; tests/integration/physics-parity.test.ts
replays it on MuJoCo WASM and compares step by step.

The actions track the clip's own hinge angles plus noise, with no assist, while
the clip's actor pushes: the reactor is shoved, stumbles and falls, a trajectory
full of foot, floor and reactor-actor contacts, where two engine builds part
first. Measured (docs/policy/README.md): the two engines are not bitwise
equal; the difference starts at rounding level and grows through the contacts.
"""

from __future__ import annotations

import base64
import hashlib
import json
from pathlib import Path

import mujoco
import numpy as np

from ..data.clip import load_clips
from .actor_pose import ActorPlacer
from .env import EnvConfig
from .reference import build_reference_set
from .spec import PolicySpec, load_spec, spec_to_json

STEPS = 300  # control steps (10 s at 30 Hz), as issue 5 asks
ACTION_NOISE = 0.15  # std of the noise on the tracking actions, policy units (x ACTION_SCALE rad)
# 0.3 until the legs' kp doubled (2026-12-18): at 0.3 the stiffer body fell at control step 23 with 23 contact steps.
# Tolerances on |qpos_wasm - qpos_python| (root position m, root quaternion, hinge angles rad), per control step.
# Measured on this fixture (generator 1.3's push, falls at control step 44): <= 1.3e-12 over the first 30 steps,
# 1.1e-10 over all 300 (WASM 3.5.1 vs Python 3.5.0; generator 1.2's fixture, falling at step 67: 4.1e-14 over 60 /
# 2.4e-12; the softer legs' fixtures: 8.2e-14 / 1.9e-11 and 1.7e-13 / 3.2e-9).
# EARLY: rounding-level agreement while the push starts, before the fall amplifies it; a float32 somewhere on one
# side, or any modelling difference, shows here at once (a 1e-9 rad change of one PD target moves qpos by 1.5e-10
# in the first step).
# ALL: ~10x the worst measured on this fixture (it was 1e-6 for a stumble that amplified differences 1000x more).
# Real mismatches are far larger (measured in Python on the softer legs' fixture): kp +0.1 % gives 6e-5 after one
# control step and 0.38 by step 30, friction -1 % 5e-4 / 0.09, timestep +0.1 % 7e-5 / 0.015.
TOLERANCE = {"early_steps": 30, "early": 1e-11, "all": 1e-9}


def b64(a: np.ndarray, dtype: str = "<f8") -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype).tobytes()).decode()


def unb64(s: str, dtype: str = "<f8") -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype).astype(np.float64)


def reference(data: Path, kind: str, start: int, model: mujoco.MjModel, spec: PolicySpec) -> tuple[dict, np.ndarray]:
    """Start state (qpos/qvel at frame `start`) of the first `kind` clip, the actor's mocap poses for each control
    step (the clip's actor, held at its last frame after the clip ends) and the reactor's hinge angles."""
    clip = next((c for c in load_clips(data) if c.kind == kind), None)
    if clip is None:
        raise ValueError(f"{data}: no '{kind}' clip")
    if not 0 <= start < clip.frames - 1:
        raise ValueError(f"start frame {start} is outside the {clip.frames}-frame clip")
    refs = build_reference_set(model, spec, [clip])
    frames = np.minimum(start + np.arange(1, STEPS + 1), clip.frames - 1)  # the frame each control step moves toward
    placer = ActorPlacer(model, json.loads(Path(spec.skeleton_path).read_text()))
    if not np.array_equal(placer.mocap_ids, np.arange(model.nmocap)):
        raise ValueError("the actor's mocap bodies are not mocap ids 0..nmocap-1 in order")
    mpos, mquat = placer.place(refs.actor[np.concatenate([[start], frames])])
    # through float32: the fixture stores them as float32, and both engines get exactly the stored values
    state = {"clip": f"{data.name}: first '{kind}' clip ({clip.frames} frames), from frame {start}",
             "qpos": refs.qpos[start], "qvel": refs.qvel[start],
             "mocap_pos": mpos.astype(np.float32).astype(np.float64),
             "mocap_quat": mquat.astype(np.float32).astype(np.float64)}
    return state, refs.qpos[frames][:, model.jnt_qposadr[model.actuator_trnid[:, 0]]]


def simulate(model: mujoco.MjModel, spec: PolicySpec, state: dict, actions: np.ndarray) -> dict[str, np.ndarray]:
    """The env's control step without assist, one mj_step at a time (as the browser steps).

    Per control step: qpos and the contact count after it, and how many of its
    physics steps had a reactor-actor contact (the fixture must exercise them).
    """
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = state["qpos"], state["qvel"]
    d.mocap_pos[:], d.mocap_quat[:] = state["mocap_pos"][0], state["mocap_quat"][0]
    mujoco.mj_forward(model, d)
    actor = model.body_mocapid >= 0
    n = len(actions)
    out = {"qpos": np.empty((n, model.nq)), "ncon": np.empty(n, dtype=int), "actor_contact": np.zeros(n, dtype=int)}
    for t, a in enumerate(actions):
        d.mocap_pos[:], d.mocap_quat[:] = state["mocap_pos"][t + 1], state["mocap_quat"][t + 1]
        d.ctrl[:] = spec.actions_to_ctrl(a, spec.default_target)
        for _ in range(spec.substeps):
            mujoco.mj_step(model, d)
            b1, b2 = model.geom_bodyid[d.contact.geom1], model.geom_bodyid[d.contact.geom2]
            out["actor_contact"][t] += bool(np.any(actor[b1] != actor[b2]))
        out["qpos"][t], out["ncon"][t] = d.qpos, d.ncon
    return out


def fallen_at(model: mujoco.MjModel, spec: PolicySpec, qpos: np.ndarray) -> int | None:
    """First control step whose head is below the env's fall height (EnvConfig.fall_head_frac), or None."""
    d, head = mujoco.MjData(model), model.body("head").id
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        if d.xpos[head, 2] < EnvConfig.fall_head_frac * spec.height:
            return t
    return None


def make_fixture(xml: Path, data: Path, kind: str = "push", start: int = 40, seed: int = 0) -> dict:
    spec = load_spec(xml)
    model = mujoco.MjModel.from_xml_path(str(xml))
    state, hinges = reference(data, kind, start, model, spec)
    rng = np.random.default_rng(seed)
    track = (hinges - spec.default_target) / spec.action_scale
    actions = (track + ACTION_NOISE * rng.standard_normal(track.shape)).astype(np.float32).astype(np.float64)
    sim = simulate(model, spec, state, actions)
    return {
        "about": "Python MuJoCo trajectory for the WASM parity test (humanx.policy.parity, "
                 "scripts/make-physics-parity-fixture.py): start state, actions (policy units; ctrl = "
                 "clip(default_target + scale*a, ctrl_range), held for `substeps` mj_step calls, no root assist), "
                 "actor mocap poses (row 0 at the start, row t+1 set before control step t), qpos and ncon after "
                 "every control step. arrays: base64 little-endian float64; arrays32: float32, exactly the values "
                 "(widened to float64) both engines were given",
        "model_sha256": hashlib.sha256(Path(xml).read_bytes()).hexdigest(),
        "engine": {"python_mujoco": mujoco.__version__, "mj_versionString": mujoco.mj_versionString()},
        "start": state["clip"],
        "clip_kind": kind,
        "start_frame": start,
        "seed": seed,
        "action_noise": ACTION_NOISE,
        "steps": STEPS,
        "substeps": spec.substeps,
        "sim_timestep": spec.sim_timestep,
        "nq": model.nq, "nv": model.nv, "nu": model.nu, "nmocap": model.nmocap,
        "root_qpos": int(model.joint("root").qposadr[0]),
        "hinge_qpos": [int(a) for a in model.jnt_qposadr[model.actuator_trnid[:, 0]]],
        "action": spec_to_json(spec)["action"],
        "tolerance": TOLERANCE,
        "ncon": sim["ncon"].tolist(),
        "actor_contact_physics_steps": int(sim["actor_contact"].sum()),
        "fallen_at_step": fallen_at(model, spec, sim["qpos"]),
        "arrays": {"qpos": b64(state["qpos"]), "qvel": b64(state["qvel"]), "trajectory": b64(sim["qpos"])},
        "arrays32": {"actions": b64(actions, "<f4"), "mocap_pos": b64(state["mocap_pos"], "<f4"),
                     "mocap_quat": b64(state["mocap_quat"], "<f4")},
    }


def fixture_inputs(fx: dict) -> tuple[dict, np.ndarray]:
    """The start state and actions stored in a fixture, as `simulate` takes them."""
    n = fx["nmocap"]
    state = {"qpos": unb64(fx["arrays"]["qpos"]), "qvel": unb64(fx["arrays"]["qvel"]),
             "mocap_pos": unb64(fx["arrays32"]["mocap_pos"], "<f4").reshape(-1, n, 3),
             "mocap_quat": unb64(fx["arrays32"]["mocap_quat"], "<f4").reshape(-1, n, 4)}
    return state, unb64(fx["arrays32"]["actions"], "<f4").reshape(fx["steps"], fx["nu"])
