"""The one source of the body: joint list, proportions, geoms, masses, limits, gains.

Everything else (humanoid.xml, skeleton.json, the procedural data generator, the
Python environment, the browser) is generated from or reads what is here.

Proportions are fractions of body height H from the segment table in
D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed. (2009),
Fig. 4.1 (after Drillis & Contini, 1966); masses are fractions of body mass from
Winter's Table 4.1 (after Dempster, 1955). Body mass follows a BMI of 22.

Frame: Y up, the person faces +Z, their left is +X (the SMPL/HumanML3D
convention). The rest pose is the SMPL T-pose: legs straight, arms horizontal.
"""

from __future__ import annotations

import math

# --- the 22 motion joints (DESIGN.md) --------------------------------------
JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
]
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]
HANDS = {"left_hand": "left_wrist", "right_hand": "right_wrist"}

# Joint sets named by the paper (interaction field, C.2 distance matrices).
KEY_JOINTS = {
    "interaction_field": ["pelvis", "head", "left_ankle", "right_ankle", "left_wrist", "right_wrist"],
    "contact_distance": ["pelvis", "left_knee", "right_knee", "left_foot", "right_foot",
                         "left_shoulder", "right_shoulder", "head", "left_wrist", "right_wrist"],
    "feet": ["left_ankle", "right_ankle", "left_foot", "right_foot"],
}

DEFAULT_HEIGHT = 1.70
BMI = 22.0

# --- rest joint positions, fraction of H (left side; right mirrors x) -------
# Heights: hip 0.530, knee 0.285, ankle 0.039, shoulder 0.818 (Winter Fig. 4.1);
# thigh 0.245, leg 0.246, upper arm 0.186, forearm 0.146, hand 0.108, foot 0.152,
# hip-joint spacing ~0.55 of hip width 0.191, shoulder joints ~0.85 of the
# biacromial half-width 0.259/2. Trunk joints interpolate SMPL's spine spacing.
_REST_LEFT = {
    "pelvis": (0.0, 0.565, 0.0),
    "left_hip": (0.052, 0.530, 0.0),
    "left_knee": (0.052, 0.285, 0.0),
    "left_ankle": (0.052, 0.039, -0.005),
    "left_foot": (0.052, 0.010, 0.080),
    "spine1": (0.0, 0.625, -0.005),
    "spine2": (0.0, 0.700, 0.0),
    "spine3": (0.0, 0.745, 0.0),
    "neck": (0.0, 0.840, -0.005),
    "head": (0.0, 0.900, 0.010),
    "left_collar": (0.045, 0.800, 0.0),
    "left_shoulder": (0.110, 0.818, -0.005),
    "left_elbow": (0.296, 0.818, -0.005),
    "left_wrist": (0.442, 0.818, -0.005),
}


def _mirror_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


def rest_fraction(name: str) -> tuple[float, float, float]:
    if name in _REST_LEFT:
        return _REST_LEFT[name]
    x, y, z = _REST_LEFT[_mirror_name(name)]
    return (-x, y, z)


# --- geoms -----------------------------------------------------------------
# Each body's collision shapes, in fractions of H, in the body's rest frame
# (origin at its joint). kind: "capsule" (from, to, radius), "box" (center,
# half sizes), "sphere" (center, radius). Left side; right mirrors x.
def _seg(a: str, b: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    pa, pb = rest_fraction(a), rest_fraction(b)
    return (0.0, 0.0, 0.0), tuple(pb[i] - pa[i] for i in range(3))


_GEOMS_LEFT = {
    "pelvis": [("capsule", (-0.052, -0.035, 0.0), (0.052, -0.035, 0.0), 0.058)],
    "left_hip": [("capsule", *_seg("left_hip", "left_knee"), 0.036)],
    "left_knee": [("capsule", *_seg("left_knee", "left_ankle"), 0.026)],
    # heel-to-ball box; sole at the floor in the rest pose
    "left_ankle": [("box", (0.0, -0.0165, 0.0175), (0.0275, 0.0225, 0.0625))],
    "left_foot": [("box", (0.0, 0.0, 0.0135), (0.0275, 0.010, 0.0135))],
    "spine1": [("capsule", (-0.040, 0.0, 0.0), (0.040, 0.0, 0.0), 0.060)],
    "spine2": [("capsule", (-0.045, 0.0, 0.0), (0.045, 0.0, 0.0), 0.062)],
    "spine3": [("capsule", (-0.055, 0.040, -0.005), (0.055, 0.040, -0.005), 0.062)],
    "neck": [("capsule", *_seg("neck", "head"), 0.026)],
    "head": [("sphere", (0.0, 0.040, 0.010), 0.060)],
    "left_collar": [("capsule", *_seg("left_collar", "left_shoulder"), 0.022)],
    "left_shoulder": [("capsule", *_seg("left_shoulder", "left_elbow"), 0.024)],
    "left_elbow": [("capsule", *_seg("left_elbow", "left_wrist"), 0.019)],
    "left_wrist": [("sphere", (0.0, 0.0, 0.0), 0.017)],
    "left_hand": [("box", (0.054, 0.0, 0.0), (0.054, 0.0125, 0.025))],
}


def geoms_fraction(body: str) -> list[tuple]:
    if body in _GEOMS_LEFT:
        return _GEOMS_LEFT[body]
    out = []
    for g in _GEOMS_LEFT[_mirror_name(body)]:
        kind, *rest = g
        if kind == "capsule":
            a, b, r = rest
            out.append((kind, (-a[0], a[1], a[2]), (-b[0], b[1], b[2]), r))
        else:
            c, s = rest
            out.append((kind, (-c[0], c[1], c[2]), s))
    return out


# --- masses, fraction of body mass (Winter Table 4.1) -----------------------
_MASS_LEFT = {
    "pelvis": 0.142, "spine1": 0.139, "spine2": 0.108, "spine3": 0.096,
    "neck": 0.012, "head": 0.069, "left_collar": 0.006, "left_shoulder": 0.028,
    "left_elbow": 0.016, "left_wrist": 0.001, "left_hand": 0.006,
    "left_hip": 0.100, "left_knee": 0.0465, "left_ankle": 0.0115, "left_foot": 0.003,
}


def mass_fraction(body: str) -> float:
    return _MASS_LEFT.get(body, _MASS_LEFT.get(_mirror_name(body), 0.0))


# --- joint limits, degrees, about the body's own x, y, z (Y-up names) -------
# Applied in the order x, then y, then z (R = Rx Ry Rz), as MuJoCo composes
# consecutive hinges. Signs for the left side; the right side mirrors (x same,
# y and z negated), because a rotation is a pseudo-vector.
_LIMITS_LEFT_DEG = {
    "left_hip": ((-125, 30), (-45, 45), (-30, 60)),
    "left_knee": ((0, 150), (-10, 10), (-10, 10)),
    "left_ankle": ((-25, 50), (-30, 30), (-30, 30)),
    "left_foot": ((-40, 20), (-10, 10), (-10, 10)),
    "spine1": ((-25, 40), (-30, 30), (-25, 25)),
    "spine2": ((-25, 40), (-30, 30), (-25, 25)),
    "spine3": ((-25, 40), (-30, 30), (-25, 25)),
    "neck": ((-40, 50), (-50, 50), (-30, 30)),
    "head": ((-40, 40), (-60, 60), (-30, 30)),
    "left_collar": ((-20, 20), (-20, 20), (-20, 30)),
    "left_shoulder": ((-90, 90), (-130, 45), (-100, 100)),
    "left_elbow": ((-90, 90), (-150, 5), (-20, 20)),
    "left_wrist": ((-90, 90), (-80, 80), (-40, 40)),
}


def limits_rad(joint: str) -> list[tuple[float, float]]:
    """[(lo, hi)] for the x, y, z hinges of a non-root joint, radians."""
    if joint in _LIMITS_LEFT_DEG:
        lim = _LIMITS_LEFT_DEG[joint]
        return [(math.radians(a), math.radians(b)) for a, b in lim]
    (xa, xb), (ya, yb), (za, zb) = _LIMITS_LEFT_DEG[_mirror_name(joint)]
    return [(math.radians(a), math.radians(b)) for a, b in ((xa, xb), (-yb, -ya), (-zb, -za))]


# --- PD gains: stiffness kp (N m / rad) and damping kd (N m s / rad) at 1.70 m,
# and the torque limit (N m). Scaled by mass and lever (H^3 relative) elsewhere.
# The leg stiffnesses were 500 / 500 / 300 until 2026-12-18: under the body's weight a
# stance knee then sat ~0.3 rad (160 N m / 500) more bent than its target, and the PD
# tracker with root assist stayed up in 80.2 % of the test reactions; doubled, 99.2 %
# (the balance teacher without assist: 54.0 % -> 58.7 %; x3 and x4 gave no more).
_GAINS_LEFT = {
    "left_hip": (1000, 50, 300), "left_knee": (1000, 50, 300), "left_ankle": (600, 30, 150),
    "left_foot": (100, 10, 40), "spine1": (800, 80, 300), "spine2": (800, 80, 300),
    "spine3": (600, 60, 250), "neck": (200, 20, 80), "head": (100, 10, 40),
    "left_collar": (300, 30, 100), "left_shoulder": (300, 30, 120),
    "left_elbow": (200, 20, 80), "left_wrist": (60, 6, 30),
}


def gains(joint: str, height: float) -> tuple[float, float, float]:
    kp, kd, fmax = _GAINS_LEFT.get(joint, _GAINS_LEFT.get(_mirror_name(joint)))
    s = (height / DEFAULT_HEIGHT) ** 3
    return kp * s, kd * s, fmax * s


ARMATURE = 0.02  # rotor inertia on every hinge; keeps stiff, light joints stable at the sim rate
SIM_TIMESTEP = 1.0 / 240.0  # 8 physics steps per 30 Hz control step
FRICTION = 1.0

# --- the standing pose (arms down, soft knees), radians per (x, y, z) hinge --
# The feet stand under the hips, as every person of the procedural data stands (motion.py: half_width is the rest
# pose's ankle spacing; 0.18 +- 0.014 m over the idle clips). With 2 deg of hip abduction the reactor stood 7 cm wider
# than any stance the planner had seen, and its plans drew the feet in, a slide no planted foot can follow: the idle
# gate (bench/gate-node.mjs --idle) fell 4.4 times a minute, 2.0 with the feet under the hips.
_DEFAULT_POSE_LEFT_DEG = {
    "left_hip": (-4, 0, 0), "left_knee": (8, 0, 0), "left_ankle": (-4, 0, 0),
    "left_shoulder": (0, 0, -78), "left_elbow": (0, -12, 0),
}


def default_pose_rad(joint: str) -> tuple[float, float, float]:
    if joint in _DEFAULT_POSE_LEFT_DEG:
        return tuple(math.radians(v) for v in _DEFAULT_POSE_LEFT_DEG[joint])
    m = _mirror_name(joint)
    if m in _DEFAULT_POSE_LEFT_DEG:
        x, y, z = _DEFAULT_POSE_LEFT_DEG[m]
        return (math.radians(x), math.radians(-y), math.radians(-z))
    return (0.0, 0.0, 0.0)


def body_mass(height: float) -> float:
    return BMI * height * height
