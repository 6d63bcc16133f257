"""A balance teacher: the root assist's wrench, made by the legs instead of an external hand.

The root assist (env.py) pushes the pelvis toward the reference with an external
spring–damper wrench; the shipped policy may not use one. This controller asks
the stance legs for the same wrench (virtual model control, as in Coros et al.
2010's generalised biped walking control): with a foot on the floor, joint
torques tau = -J^T W on the joints between that foot and the pelvis push the
pelvis with W (J: the Jacobian of a point fixed to the foot, evaluated at the
pelvis, over those joints). The torques become offsets of the position
actuators' targets (tau / kp), i.e. actions in the policy's residual action
space, so the teacher's actions can be imitated by the policy network. On top of
that feedback, every hinge gets the torque the reference's own motion needs
(inverse dynamics, fed forward), and a swing foot aims where the reference's
foot would land, shifted by the body's error.

Measured on the 126 validation clips (generator 1.3, no assist): feedback only,
with the softer swing of before (800 N/m, <= 200 N), 65.9 % stay up and on track;
with the feed-forward, the stiffer swing and the shifted foot target 72.2 %
(of the 63 clips where the reactor steps: 20 -> 28; each change alone gave +1, +4 and +1).
The same with the joint damping's share of the feed-forward moved into the policy's PD base
(spec.pd_base), where the student sees it too: 72.2 %. A quarter of the body's weight and vertical
damping added to the pelvis force, and an unloaded planted foot pressed down (TeacherGains.weight, kd_z,
plant): stepping validation clips 28 -> 36 of 63, test split 73.0 -> 77.0 %.

It uses privileged state (contacts, Jacobians) that the policy does not see;
the policy is distilled from it (distill.py), then trained on with PPO.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .env import TrackingEnv
from .feasibility import inverse_frames


@dataclass
class TeacherGains:
    kp: float = 1500.0  # N/m, pelvis position toward the reference
    kd: float = 150.0  # N s/m, pelvis velocity toward the reference's
    max_force: float = 500.0  # N
    rot_kp: float = 300.0  # N m/rad
    rot_kd: float = 30.0  # N m s/rad
    max_torque: float = 150.0  # N m
    swing_kp: float = 1600.0  # N/m, swing ankle toward the reference ankle
    swing_kd: float = 80.0  # N s/m
    swing_max: float = 400.0  # N
    lift: float = 0.02  # m, reference ankle above its standing height: that foot swings
    # The swing ankle's target moves with the body's error, so a body that lags lands its foot where the
    # reference would relative to itself (position) and a little short when it is slow (velocity, s ~ 1/omega
    # of the inverted pendulum), which lets it fall forward into the next step.
    place: float = 0.5  # share of the pelvis's horizontal position error
    place_vel: float = 0.3  # s, times the pelvis's horizontal velocity error
    feedforward: float = 1.0  # share of the reference's inverse-dynamics hinge torques added to the feedback
    # Share of the body's weight added to the pelvis force. The inverse dynamics above has contacts off, so the
    # floor's part (the weight) is left to the feedback, and the stance knees carried it by sagging 3-9 mm below
    # the reference. All of it (1.0) lifted the pelvis 4-8 mm above and fell on every stepping clip; 0.1-0.5
    # tracked 29-34 of the 63 stepping validation clips (none: 28), 0.25 the most.
    weight: float = 0.25
    # Extra vertical damping toward the reference's pelvis velocity, outside max_force: a landing foot bounced the
    # body up at 0.5-0.7 m/s into a hop of 0.1-0.3 s, after which it lagged or fell. Inside the capped force it
    # changed nothing; outside, 300 / 600 / 800 / 1000 / 2000 N s/m tracked 34 / 37 / 37 / 35 / 34 of the 63
    # stepping validation clips (34 without).
    kd_z: float = 700.0
    # N down on an unloaded foot that the reference has on the floor. With the two terms above, a standing body
    # shoved backwards balanced on one foot, the other hovering 3-7 mm up (the swing pull on it: 5-11 N), and
    # drifted 0.66 m off its spot (tests/test_policy_teacher.py); with 300 N it ends 0.017 m off. Stepping clips:
    # 36 of 63 on validation (without: 36), 34 on test (35).
    plant: float = 300.0
    # Share of the loaded feet's horizontal offset from the reference's feet that moves the pelvis's target with
    # them: the pelvis is held over the feet the body stands on, as the reference holds it over its own, and the
    # feet's placement closes the rest. At 0 a body standing 6-9 cm beside a still reference in the page was
    # pushed toward it through one leg and walked off sideways (docs/policy/README.md, "The teacher walks off a
    # still reference"). 126 validation clips: 0 / 0.5 / 0.75 / 1.0: 99 / 97 / 99 / (stepping clips 36 -> 32 of 63).
    support: float = 0.75


class BalanceTeacher:
    def __init__(self, env: TrackingEnv, gains: TeacherGains | None = None, tau_ref: np.ndarray | None = None) -> None:
        """`tau_ref`: the feed-forward torques of `_reference_torques` for env.refs, when another teacher on the same
        references has them already."""
        self.env, self.g = env, gains or TeacherGains()
        m = env.model
        self.floor = m.geom("floor").id
        self.jac_p, self.jac_r = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        # per leg: the bodies that touch the floor, the ankle body (the Jacobians' body), its actuators and their dofs
        self.legs = []
        act_dof = m.jnt_dofadr[m.actuator_trnid[:, 0]]
        for side in ("left", "right"):
            bodies = [m.body(f"{side}_{n}").id for n in ("ankle", "foot")]
            chain = [m.body(f"{side}_{n}").id for n in ("hip", "knee", "ankle", "foot")]
            acts = np.flatnonzero(np.isin(m.jnt_bodyid[m.actuator_trnid[:, 0]], chain))
            self.legs.append((set(bodies), m.body(f"{side}_ankle").id, acts, act_dof[acts]))
        self.kp = env.spec.kp
        self.weight = float(m.body_subtreemass[env.pelvis] * -m.opt.gravity[2])  # N, the reactor's
        self.ankles = [env.spec.joint_names.index(f"{s}_ankle") for s in ("left", "right")]
        # the ankle's height when its foot is flat on the floor, as the references have it
        self.ankle_stand = float(np.percentile(env.refs.pos[:, self.ankles, 2], 5))
        self.tau_ref = tau_ref if tau_ref is not None or not self.g.feedforward else self._reference_torques(act_dof)
        # per env, world-frame horizontal shifts of the swing feet's and the pelvis's targets (lookahead.py sets them)
        self.swing_offset = np.zeros((env.cfg.num_envs, 2))
        self.pelvis_offset = np.zeros((env.cfg.num_envs, 2))

    def _reference_torques(self, act_dof: np.ndarray) -> np.ndarray:
        """(F, nu): each actuated hinge's torque that moves the body along the reference, from inverse dynamics
        with contacts off (the free joint's part, the wrench the floor must give, is left to the feedback: fed
        forward through the stance legs it made the teacher worse, 20 -> 11-13 of 63 stepping clips)."""
        m, refs = self.env.model, self.env.refs
        out = np.zeros((len(refs.qpos), len(act_dof)))
        disable = mujoco.mjtDisableBit.mjDSBL_CONTACT
        if self.env.spec.lead_max:  # the base's lead already gives the damping's share (spec.pd_base)
            disable |= mujoco.mjtDisableBit.mjDSBL_DAMPER
        for s, n in zip(refs.starts, refs.lengths):
            for f, d in inverse_frames(m, refs.qpos[s : s + n], refs.qvel[s : s + n], self.env.spec.fps, disable):
                out[s + f] = d.qfrc_inverse[act_dof]
        # No actuator gives more. The planner roll-outs' angle flips asked for up to 120x that, and as labels
        # those few frames dominated the student's loss.
        return np.clip(out, self.env.spec.force_range[:, 0], self.env.spec.force_range[:, 1])

    def wrench(self, d: mujoco.MjData, qref: np.ndarray, vref: np.ndarray) -> np.ndarray:
        """The assist's wrench (world frame, on the pelvis origin) toward reference qpos/qvel."""
        g, pel = self.g, self.env.pelvis
        pos, rot = d.xpos[pel], d.xmat[pel].reshape(3, 3)
        vel, angvel = d.qvel[:3], d.qvel[3:6]  # free joint: world linear velocity, body-frame angular
        angvel_w = rot @ angvel
        f = g.kp * (qref[:3] - pos) + g.kd * (vref[:3] - vel)
        f *= min(1.0, g.max_force / max(np.linalg.norm(f), 1e-9))
        r_ref = Rotation.from_quat(qref[[4, 5, 6, 3]]).as_matrix()
        err = Rotation.from_matrix(r_ref @ rot.T).as_rotvec()
        t = g.rot_kp * err + g.rot_kd * (r_ref @ vref[3:6] - angvel_w)
        t *= min(1.0, g.max_torque / max(np.linalg.norm(t), 1e-9))
        return np.concatenate([f, t])

    def stance(self, d: mujoco.MjData) -> np.ndarray:
        """Normal force of the floor on each foot (2,)."""
        out, m, f6 = np.zeros(2), self.env.model, np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 != self.floor and c.geom2 != self.floor:
                continue
            other = m.geom_bodyid[c.geom2 if c.geom1 == self.floor else c.geom1]
            for k, (bodies, *_) in enumerate(self.legs):
                if other in bodies:
                    mujoco.mj_contactForce(m, d, i, f6)
                    out[k] += abs(f6[0])
        return out

    def actions(self) -> np.ndarray:
        """(N, nu) residual actions for the env's current state and next reference frame, on the PD targets of the
        reference it tracks (which the env's are not where it observes another: TrackingEnv.tracked_base_offset)."""
        env, m, g = self.env, self.env.model, self.g
        n = env.cfg.num_envs
        nxt = env._clip_frame(np.arange(n), 1)
        acts = np.zeros((n, m.nu))
        for i, d in enumerate(env.datas):
            f = nxt[i]
            # the reference as the policy observes it: moved over the floor by the leash (zero without one)
            shift = env.ref_shift[i]
            load = self.stance(d)
            swing = env.refs.pos[f, self.ankles, 2] > self.ankle_stand + g.lift
            targets = env.refs.pos[f, self.ankles].copy()
            targets[:, :2] += shift + (g.place * (d.xpos[env.pelvis, :2] - env.refs.qpos[f, :2] - shift)
                                       + g.place_vel * (d.qvel[:2] - env.refs.qvel[f, :2]))
            targets[:, :2] += self.swing_offset[i]
            stance = (load > 1.0) & ~swing
            if not stance.any():
                stance = load > 1.0  # the reference lifts every loaded foot: push with those anyway
            tau = np.zeros(m.nu)
            if self.tau_ref is not None:
                tau += g.feedforward * self.tau_ref[f]
            if stance.any():
                qref = env.refs.qpos[f].copy()
                qref[:2] += shift + self.pelvis_offset[i]
                if load.sum() > 1.0:
                    feet = np.stack([d.xpos[leg[1], :2] for leg in self.legs]) - env.refs.pos[f, self.ankles, :2] - shift
                    qref[:2] += g.support * (load @ feet) / load.sum()
                w = self.wrench(d, qref, env.refs.qvel[f])
                w[2] += g.weight * self.weight + g.kd_z * (env.refs.qvel[f, 2] - d.qvel[2])
                share = np.where(stance, load, 0.0)
                share /= share.sum()
                for k in np.flatnonzero(stance):
                    _, body, acts_k, dofs_k = self.legs[k]
                    mujoco.mj_jac(m, d, self.jac_p, self.jac_r, d.xpos[env.pelvis], body)
                    tau[acts_k] -= share[k] * (self.jac_p[:, dofs_k].T @ w[:3] + self.jac_r[:, dofs_k].T @ w[3:])
            # Swing legs: a virtual force pulls the ankle toward the reference's. Without it the
            # PD tracker's swing lags and steps land short (measured: walk_at 0 -> 3 of 9 clips).
            for k in np.flatnonzero(~stance):
                _, ankle, acts_k, dofs_k = self.legs[k]
                vel = np.zeros(6)
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ankle, vel, 0)
                fs = g.swing_kp * (targets[k] - d.xpos[ankle]) + g.swing_kd * (env.refs.vel[f, self.ankles[k]] - vel[3:])
                fs *= min(1.0, g.swing_max / max(np.linalg.norm(fs), 1e-9))
                if not swing[k]:
                    fs[2] -= g.plant
                mujoco.mj_jac(m, d, self.jac_p, self.jac_r, d.xpos[ankle], ankle)
                tau[acts_k] += self.jac_p[:, dofs_k].T @ fs
            acts[i] = tau / self.kp / env.spec.action_scale
        return acts + env.tracked_base_offset()
