"""Motion primitives for one procedurally animated person.

A `Person` is built in three layers, each a full-length array over frames:
1. locomotion: world targets for both ankles (footsteps: stance feet stay put,
   swing feet lift and move with minimum jerk); the pelvis follows the feet;
2. pose layers: additive joint angles (breathing, bows, leans) and pelvis offsets;
3. effectors: arm IK toward world targets and head look-at, blended in by weights.
`finalize()` solves the legs by IK for the ankle targets, clips every angle to the
skeleton's limits and runs forward kinematics, so positions always come from angles.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import convolve1d, gaussian_filter1d

from ...body import forward_kinematics, make_skeleton
from ...body.anthropometry import DEFAULT_HEIGHT, HANDS, mass_fraction
from ...body.skeleton import euler_xyz_to_matrix
from ..clip import FPS
from .ik import arm_ik, leg_ik

LEFT, RIGHT = 0, 1
SIDES = ("left", "right")
UP = np.array([0.0, 1.0, 0.0])
GRAVITY = 9.81  # m/s²
BALANCE_ITERATIONS = 3  # Person._balance(); a beckon test clip's frames > 3 cm outside the feet: 2 % (none: 7 %)
MAX_BALANCE_SHIFT = 0.1  # m, the most _balance() moves the pelvis per iteration
BALANCE_SLOW_FRAMES = 20.0  # σ of the slow part of the shift, which _balance() leaves alone


def min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def ramp(T: int, on: float, full: float, off: float | None = None, end: float | None = None) -> np.ndarray:
    """Weight 0 -> 1 over frames [on, full], back to 0 over [off, end] (min-jerk edges)."""
    f = np.arange(T, dtype=float)
    w = min_jerk((f - on) / max(full - on, 1.0))
    if off is not None:
        w = w * (1.0 - min_jerk((f - off) / max(end - off, 1.0)))
    return w


def yaw_rot(yaw: np.ndarray) -> np.ndarray:
    z = np.zeros_like(yaw)
    return euler_xyz_to_matrix(np.stack([z, yaw, z], -1))


def heading(yaw) -> np.ndarray:
    """Unit forward vector(s) on the floor for yaw about +Y (yaw 0 faces +Z)."""
    yaw = np.asarray(yaw, dtype=float)
    return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)


def yaw_of(v: np.ndarray) -> np.ndarray:
    return np.arctan2(v[..., 0], v[..., 2])


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def zero_moment_point(skel, pos: np.ndarray) -> np.ndarray:
    """(T, 3) the point on the floor about which gravity and the segments' accelerations have no moment, i.e. the
    centre of pressure a motion (joint positions (T, 22, 3), Y-up, FPS) asks of the floor. Each segment's mass
    (anthropometry; a hand's with its wrist) sits at its bone's middle (between its joint and its first child; at the
    joint for end segments)."""
    child = [next((k for k, p in enumerate(skel.parents) if p == j), j) for j in range(len(skel.names))]
    mass = np.array([mass_fraction(n) + sum(mass_fraction(h) for h, w in HANDS.items() if w == n) for n in skel.names])
    x = 0.5 * (pos + pos[:, child])
    a = np.gradient(np.gradient(x, 1.0 / FPS, axis=0), 1.0 / FPS, axis=0)
    load = mass[None] * (a[..., 1] + GRAVITY)  # (T, J) each segment's share of the vertical floor force
    out = np.zeros((len(pos), 3))
    for h in (0, 2):  # horizontal axes (Y-up)
        out[:, h] = (np.sum(load * x[..., h], 1) - np.sum(mass[None] * x[..., 1] * a[..., h], 1)) / load.sum(1)
    return out


class Person:
    """One body over T frames. Positions are world, Y-up; yaw 0 faces +Z; the body's left is +X."""

    def __init__(self, height: float, pos_xz, yaw: float, T: int, rng: np.random.Generator):
        self.skel = make_skeleton(round(float(height), 2))
        self.h = self.skel.height
        self.s = self.h / DEFAULT_HEIGHT  # scale for lengths tuned on the default body
        self.T, self.rng = T, rng
        sk = self.skel
        self.ankle_h = sk.rest[sk.index("left_ankle"), 1]
        self.half_width = abs(sk.rest[sk.index("left_ankle"), 0])
        self.leg_len = np.linalg.norm(sk.offsets[sk.index("left_knee")]) + np.linalg.norm(
            sk.offsets[sk.index("left_ankle")]
        )
        # pelvis height over flat feet in the standing pose (soft knees)
        p, _ = forward_kinematics(sk, np.zeros(3), np.eye(3), sk.default_pose)
        self.stand_h = self.ankle_h - p[sk.index("left_ankle"), 1]
        self.feet = np.zeros((2, T, 3))
        self.foot_yaw = np.zeros((2, T))
        self.lift = np.zeros((2, T))
        c = np.array([pos_xz[0], 0.0, pos_xz[1]])
        for side in (LEFT, RIGHT):
            self._place(side, 0, c, yaw)
        self.free = 0  # first frame at which the feet are not committed to a step
        self.next_foot = int(rng.integers(2))
        self.angles = np.broadcast_to(sk.default_pose, (T, 22, 3)).copy()
        self.pelvis_off = np.zeros((T, 3))  # world offset added to the feet-derived pelvis
        self.pelvis_tilt = np.zeros((T, 3))  # pitch (forward +), roll, extra yaw
        self.arm_swing = 1.0
        self.root_pos = self.root_rot = None
        self._idle()

    # --- locomotion ---------------------------------------------------------
    def _foot_target(self, side: int, center: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
        lateral = (1.0 if side == LEFT else -1.0) * self.half_width
        out = heading(yaw + np.pi / 2) * lateral  # +X is the body's left at yaw 0
        toe_out = 0.06 if side == LEFT else -0.06
        p = center + out
        p[1] = self.ankle_h
        return p, yaw + toe_out

    def _place(self, side, f0, center, yaw):
        p, y = self._foot_target(side, center, yaw)
        self.feet[side, f0:] = p
        self.foot_yaw[side, f0:] = y

    def step(self, side: int, f0: int, n: int, pos: np.ndarray, yaw: float, clearance: float) -> int:
        """Swing one foot from where it is at f0 to (pos, yaw) over n frames; it stays there afterwards."""
        T = self.T
        if f0 >= T:
            return f0
        f1 = min(f0 + n, T)
        s = (np.arange(f0, f1) - f0 + 1) / n
        p0, y0 = self.feet[side, f0].copy(), self.foot_yaw[side, f0]
        # lift first, move, then set down: the foot is never low while it moves
        g = min_jerk((s - 0.08) / 0.84)[:, None]
        bump = np.sin(np.pi * s)
        self.feet[side, f0:f1] = p0 + (pos - p0) * g
        self.feet[side, f0:f1, 1] = self.ankle_h + clearance * bump
        self.foot_yaw[side, f0:f1] = y0 + wrap(yaw - y0) * g[:, 0]
        self.lift[side, f0:f1] = bump
        self.feet[side, f1:] = pos
        self.feet[side, f1:, 1] = self.ankle_h
        self.foot_yaw[side, f1:] = y0 + wrap(yaw - y0)
        return f1

    def center(self, f: int) -> np.ndarray:
        f = min(f, self.T - 1)
        return 0.5 * (self.feet[0, f] + self.feet[1, f]) * np.array([1.0, 0.0, 1.0])

    def yaw(self, f: int) -> float:
        f = min(f, self.T - 1)
        y0, y1 = self.foot_yaw[:, f]
        return float(y0 + 0.5 * wrap(y1 - y0))

    def _timing(self, period: float) -> tuple[int, int]:
        interval = max(int(round(period * FPS * math.sqrt(self.s))), 6)
        return interval, max(int(round(0.8 * interval)), 5)

    def _run(self, f0: int, plan, period: float, clearance: float) -> int:
        """Execute (foot, center, yaw) steps one interval apart; returns the frame the last foot lands."""
        interval, swing = self._timing(period)
        f = f0
        for side, ci, yi in plan:
            p, y = self._foot_target(side, ci, yi)
            self.step(side, f, swing, p, y, clearance * self.s)
            f += interval
        self.free = f - interval + swing if plan else f0
        return self.free

    def walk_path(
        self,
        f0: int,
        waypoints,
        goal_yaw: float,
        step_len: float = 0.55,
        period: float = 0.52,
        clearance: float = 0.06,
        first: int | None = None,
    ) -> int:
        """Walk forward through floor points [(x, z), ...] and stop at the last one facing goal_yaw."""
        f0 = max(f0, self.free)
        pts = np.array([self.center(f0)] + [[x, 0.0, z] for x, z in waypoints])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
        total = float(seg.sum())
        if total < 0.05:
            return f0
        n = max(1, math.ceil(total / (step_len * self.s)))
        arc = np.linspace(0.0, total, n + 1)[1:]
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        k = np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(seg) - 1)
        t = ((arc - cum[k]) / np.maximum(seg[k], 1e-9))[:, None]
        centers = pts[k] + (pts[k + 1] - pts[k]) * t
        yaws = [float(yaw_of(pts[i + 1] - pts[i])) for i in k]
        # people turn on the spot before setting off in a new direction, and after arriving
        if abs(wrap(yaws[0] - self.yaw(f0))) > np.radians(60):
            f0 = self.turn_to(f0, yaws[0])
        end_yaw = goal_yaw if abs(wrap(goal_yaw - yaws[-1])) < np.radians(60) else yaws[-1]
        end = self._run(f0, self._alternating(centers, yaws, end_yaw, first), period, clearance)
        return self.turn_to(end, goal_yaw) if end_yaw != goal_yaw else end

    def walk_to(
        self,
        f0: int,
        goal_xz,
        goal_yaw: float,
        step_len: float = 0.55,
        period: float = 0.52,
        face_yaw: float | None = None,
        clearance: float = 0.06,
        first: int | None = None,
    ) -> int:
        """Step from the current stance to stand at goal_xz facing goal_yaw; returns the frame the feet settle.

        Walks forward along the path unless face_yaw is given; then it side-steps (step-together)
        or backs up while still facing face_yaw, as people do when they keep an eye on someone.
        """
        f0 = max(f0, self.free)
        c0 = self.center(f0)
        goal = np.array([goal_xz[0], 0.0, goal_xz[1]])
        delta = goal - c0
        dist = float(np.linalg.norm(delta))
        if dist < 0.05:
            return self.turn_to(f0, goal_yaw)
        off = abs(float(wrap(yaw_of(delta) - face_yaw))) if face_yaw is not None else 0.0
        if off < np.radians(50):
            return self.walk_path(f0, [goal_xz], goal_yaw, step_len, period, clearance, first)
        n = max(1, math.ceil(dist / (0.6 * step_len * self.s)))
        centers = c0 + delta * (np.arange(1, n + 1) / n)[:, None]
        if off > np.radians(130):  # backing up: short alternating steps
            plan = self._alternating(centers, [face_yaw] * n, goal_yaw, first)
        else:  # side-stepping: lead foot out, trail foot closes
            lead = LEFT if delta @ heading(face_yaw + np.pi / 2) > 0 else RIGHT
            plan = []
            for i, ci in enumerate(centers, start=1):
                yi = face_yaw + wrap(goal_yaw - face_yaw) * i / n
                plan += [(lead, ci, yi), (1 - lead, ci, yi)]
        return self._run(f0, plan, period, clearance)

    def _alternating(self, centers, yaws, goal_yaw, first):
        """Alternate feet over step centers, turning to goal_yaw on the last, then close the stance."""
        side = self.next_foot if first is None else first
        plan = []
        for i, ci in enumerate(centers):
            plan.append((side, ci, yaws[i] if i < len(centers) - 1 else goal_yaw))
            side = 1 - side
        plan.append((side, centers[-1], goal_yaw))
        self.next_foot = 1 - side
        return plan

    def turn_to(self, f0: int, yaw: float, period: float = 0.45) -> int:
        """Turn in place with small steps (at most ~50 degrees per pair of steps)."""
        f0 = max(f0, self.free)
        y0 = self.yaw(f0)
        d = float(wrap(yaw - y0))
        if abs(d) < np.radians(8):
            return f0
        c = self.center(f0)
        lead = LEFT if d > 0 else RIGHT
        n = math.ceil(abs(d) / np.radians(50))
        plan = [(side, c, y0 + d * i / n) for i in range(1, n + 1) for side in (lead, 1 - lead)]
        return self._run(f0, plan, period, 0.04)

    # --- pose layers ----------------------------------------------------------
    def _idle(self):
        """Breathing and a slow weight shift, always on underneath everything else."""
        rng, T = self.rng, self.T
        t = np.arange(T) / FPS
        breath = np.sin(2 * np.pi * t / rng.uniform(3.0, 5.0) + rng.uniform(0, 6.3))
        for name in ("spine2", "spine3"):
            self.angles[:, self.skel.index(name), 0] += 0.012 * breath
        for name in ("left_collar", "right_collar"):
            j = self.skel.index(name)
            self.angles[:, j, 2] += (0.02 if name.startswith("left") else -0.02) * breath
        self.sway = (
            rng.uniform(0.008, 0.025) * self.s * np.sin(2 * np.pi * t / rng.uniform(3.0, 7.0) + rng.uniform(0, 6.3))
        )

    def add(self, joint: str, axis: int, values: np.ndarray) -> None:
        self.angles[:, self.skel.index(joint), axis] += values

    def bow(self, f0: int, depth: float, down: float, hold: float, up: float) -> tuple[int, int]:
        """Bend forward at the hips and spine and come back up; returns (start, end) frames."""
        T = self.T
        f_full = f0 + down * FPS
        f_off = f_full + hold * FPS
        w = ramp(T, f0, f_full, f_off, f_off + up * FPS)
        self.pelvis_tilt[:, 0] += 0.55 * depth * w
        for name in ("spine1", "spine2", "spine3"):
            self.add(name, 0, 0.12 * depth * w)
        self.add("neck", 0, 0.15 * depth * w)
        # the arms keep hanging roughly plumb instead of swinging back with the trunk
        for name in ("left_shoulder", "right_shoulder"):
            self.add(name, 0, -0.7 * 0.91 * depth * w)
        # hips move back over the heels to keep the weight over the feet
        self.pelvis_off += -heading(self.yaw(f0))[None] * (0.14 * self.s * depth * w)[:, None]
        return f0, int(f_off + up * FPS)

    # --- effectors (after prepare) --------------------------------------------
    def prepare(self) -> None:
        """Pelvis trajectory from the feet, pose offsets and walking arm swing."""
        T, sk = self.T, self.skel
        # Over the ground the pelvis moves as the centre of mass of an inverted pendulum on the feet: the
        # centre of pressure p is on the stance foot while the other swings (between the feet while both
        # are down), and the pelvis is the bounded solution of x'' = ω²(x − p), i.e. p convolved with
        # (ω/2)·exp(−ω|τ|). It shifts over the stance foot before the other lifts and sways from foot to
        # foot; the former path (a smoothed mean of the feet) lifted a foot with the body 6–8 cm beside
        # the one it stood on, and a simulated body following it fell sideways (docs/policy/README.md).
        down = (self.lift == 0).astype(float)
        down[:, down.sum(0) == 0] = 1.0
        cop = (down[0, :, None] * self.feet[0] + down[1, :, None] * self.feet[1]) / down.sum(0)[:, None]
        omega = math.sqrt(GRAVITY / self.stand_h)
        tau = np.arange(-int(5 * FPS / omega), int(5 * FPS / omega) + 1) / FPS
        kernel = np.exp(-omega * np.abs(tau))
        mid = convolve1d(cop, kernel / kernel.sum(), axis=0, mode="nearest")
        yaws = np.unwrap(self.foot_yaw, axis=1)
        yaw = gaussian_filter1d(yaws[0] + 0.5 * wrap(yaws[1] - yaws[0]), 3.0, mode="nearest")
        yaw = yaw + self.pelvis_tilt[:, 2]
        side = heading(yaw + np.pi / 2)
        pos = mid + side * self.sway[:, None] + self.pelvis_off
        rot = yaw_rot(yaw) @ euler_xyz_to_matrix(
            np.stack([self.pelvis_tilt[:, 0], np.zeros(T), self.pelvis_tilt[:, 1]], -1)
        )
        pos[:, 1] = self.stand_h + self.pelvis_off[:, 1]
        # the pelvis may not rise beyond what both legs reach (walking bob comes from here)
        cap = np.full(T, np.inf)
        for s in (LEFT, RIGHT):
            hip_off = np.einsum("tij,j->ti", rot, sk.offsets[sk.index(f"{SIDES[s]}_hip")])
            hd = np.linalg.norm((pos + hip_off - self.feet[s])[:, [0, 2]], axis=-1)
            reach = np.sqrt(np.maximum((0.975 * self.leg_len) ** 2 - hd**2, 0.0))
            cap = np.minimum(cap, self.feet[s, :, 1] + reach - hip_off[:, 1])
        y = np.minimum(pos[:, 1], cap)
        pos[:, 1] = np.minimum(gaussian_filter1d(y, 2.0, mode="nearest"), cap)
        self.root_pos, self.root_rot, self.yaw_t = pos, rot, yaw
        # arms swing opposite to the legs: each arm follows the other foot's lead
        fwd = heading(yaw)
        for s in (LEFT, RIGHT):
            lead = np.sum((self.feet[1 - s] - pos) * fwd, -1) / self.s
            j = sk.index(f"{SIDES[s]}_shoulder")
            self.angles[:, j, 0] += -1.0 * self.arm_swing * lead
            self.angles[:, sk.index(f"{SIDES[s]}_elbow"), 1] += (
                (-1 if s == LEFT else 1) * 0.6 * self.arm_swing * np.maximum(lead, 0)
            )
        self._balance(cop, kernel / kernel.sum())

    def fk(self) -> tuple[np.ndarray, np.ndarray]:
        return forward_kinematics(self.skel, self.root_pos, self.root_rot, self.clipped())

    def clipped(self) -> np.ndarray:
        lim = self.skel.limits
        a = self.angles.copy()
        a[:, 1:] = np.clip(a[:, 1:], lim[1:, :, 0], lim[1:, :, 1])
        return a

    def chest_frame(self, pos=None, rot=None):
        """(spine3 position, spine3 rotation) per frame."""
        if pos is None:
            pos, rot = self.fk()
        j = self.skel.index("spine3")
        return pos[:, j], rot[:, j]

    def body_point(self, local: np.ndarray, side: int = LEFT, pos=None, rot=None) -> np.ndarray:
        """A point given in the chest frame (x outward for `side`, y up, z forward) scaled by body size."""
        c, r = self.chest_frame(pos, rot)
        local = np.array(local, dtype=float) * self.s
        if local.ndim == 1:
            local = np.broadcast_to(local, (self.T, 3)).copy()
        else:
            local = local.copy()
        if side == RIGHT:
            local[:, 0] *= -1
        return c + np.einsum("tij,tj->ti", r, local)

    def reach(self, side: int, target: np.ndarray, weight: np.ndarray, pole_local=(0.6, -1.0, -0.3)) -> None:
        """Blend the arm toward the IK solution putting the wrist at `target` (T, 3 world)."""
        on = np.flatnonzero(weight > 1e-4)
        if len(on) == 0:
            return
        span = slice(on[0], on[-1] + 1)  # only where the arm is driven
        pos, rot = self.fk()
        pos, rot = pos[span], rot[span]
        sk = self.skel
        sh = sk.index(f"{SIDES[side]}_shoulder")
        elbow = sk.index(f"{SIDES[side]}_elbow")
        pole_local = np.array(pole_local, dtype=float)
        if side == RIGHT:
            pole_local[0] *= -1
        pole = np.einsum("tij,j->ti", rot[:, sk.index("spine3")], pole_local)
        base = self.angles[span]
        _, sa, ea = arm_ik(sk, SIDES[side], rot[:, sk.parents[sh]], pos[:, sh], target[span], pole, base[:, sh])
        w = weight[span, None]
        # blended in angle space: near this joint order's gimbal lock (arm straight ahead)
        # a rotation-space blend decomposes into wild, limit-clipped angles
        base[:, sh] = (1 - w) * base[:, sh] + w * sa
        base[:, elbow] = (1 - w) * base[:, elbow] + w * ea

    def look_at(self, target: np.ndarray, weight: np.ndarray) -> None:
        """Turn neck and head toward a world point (T, 3)."""
        pos, rot = self.fk()
        sk = self.skel
        d = np.einsum("tji,tj->ti", rot[:, sk.index("spine3")], target - pos[:, sk.index("head")])
        yaw = np.arctan2(d[:, 0], d[:, 2])
        pitch = -np.arctan2(d[:, 1], np.hypot(d[:, 0], d[:, 2]))
        yaw, pitch = np.clip(yaw, -1.8, 1.8) * weight, np.clip(pitch, -0.8, 0.8) * weight
        self.add("neck", 1, 0.45 * yaw)
        self.add("head", 1, 0.55 * yaw)
        self.add("neck", 0, 0.5 * pitch)
        self.add("head", 0, 0.5 * pitch)

    def _solve_legs(self) -> np.ndarray:
        sk = self.skel
        for s in (LEFT, RIGHT):
            hip, *legs = leg_ik(sk, SIDES[s], self.root_pos, self.root_rot, self.feet[s], self.foot_yaw[s])
            for k, ang in enumerate(legs):  # hip, knee, ankle, toe joints are 3 apart in the joint order
                self.angles[:, hip + 3 * k] = ang
        return self.clipped()

    def _balance(self, pivot: np.ndarray, kernel: np.ndarray) -> None:
        """The pelvis moved over the ground until the whole body's zero-moment point is the pendulum's pivot (T, 3),
        through prepare()'s pendulum `kernel`.

        prepare() moves the pelvis as an inverted pendulum on the stance foot, but the swinging leg, arms and
        trunk have momentum of their own: at lift-off a swing leg's push forward asked the floor for a centre of
        pressure 0.2 m behind the stance heel, which no tracker can follow (docs/policy/README.md, "What the
        references ask of the floor"). The pelvis shift that moves the zero-moment point by e is e through the
        pendulum's own kernel (x − x''/ω² = e); the legs are re-solved onto the same footsteps each time.
        - Only the fast part of the shift is applied: a held lean (into a hug's partner, who holds it) stays.
        - It runs at the end of prepare(), before the scripts reach for anything, so hands meet where the
          scripts put them; the arms' reaching is not balanced (a few % of the mass each).
        - Making the centre of mass, not the zero-moment point, follow the pendulum made references worse: the
          pelvis then counters the leg's push at hip height, a moment of its own. Keeping the pelvis within the
          legs' reach after each shift (as prepare() does) made them worse too: the height kinks it leaves
          are vertical accelerations; MAX_BALANCE_SHIFT keeps the feet on the floor instead."""
        for _ in range(BALANCE_ITERATIONS):
            self._solve_legs()
            pos, _ = self.fk()
            err = zero_moment_point(self.skel, pos) - pivot
            err[:, 1] = 0.0
            shift = convolve1d(err, kernel, axis=0, mode="nearest")
            shift = shift - gaussian_filter1d(shift, BALANCE_SLOW_FRAMES, axis=0, mode="nearest")
            # a scripted stumble (push) asks for metres: beyond a few centimetres the legs would leave the floor
            shift *= np.minimum(1.0, MAX_BALANCE_SHIFT / np.maximum(np.linalg.norm(shift, axis=-1), 1e-9))[:, None]
            self.root_pos = self.root_pos - shift

    def finalize(self):
        """Legs by IK onto the ankle targets, limits, FK. Returns positions, angles, root_pos, root_rot."""
        ang = self._solve_legs()
        pos, _ = forward_kinematics(self.skel, self.root_pos, self.root_rot, ang)
        return pos, ang, self.root_pos, self.root_rot
