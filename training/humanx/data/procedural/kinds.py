"""The interaction scripts: for each kind, an actor cue and the reactor's answer.

Every script draws its own positions, headings, timing and amplitudes from the
clip's random generator, sets both people's motion with the primitives in
`motion.py`, and records the cue onset and the reaction onset (frames) in meta.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..clip import FPS
from .motion import LEFT, RIGHT, Person, heading, min_jerk, ramp, wrap, yaw_of

T_MAX = 240
T_MIN = 120


@dataclass
class Scene:
    actor: Person
    reactor: Person
    rng: np.random.Generator
    meta: dict = field(default_factory=dict)
    end: int = T_MAX  # frames used; the clip is cut to [T_MIN, T_MAX]

    @property
    def T(self) -> int:
        return self.actor.T

    def delay(self) -> int:
        """The reactor's response delay: 150-500 ms after the cue onset, in frames."""
        return int(self.rng.integers(5, 16))

    def mark(self, cue: int, response: int) -> None:
        self.meta.update(cue_frame=int(cue), response_frame=int(response), delay_s=(response - cue) / FPS)

    def gap(self) -> float:
        return float(np.linalg.norm(self.reactor.center(0) - self.actor.center(0)))

    def toward(self, a: Person, b: Person, f: int = 0) -> float:
        """Yaw from a's feet to b's feet at frame f."""
        return float(yaw_of(b.center(f) - a.center(f)))


def _heights(rng) -> tuple[float, float]:
    return tuple(float(round(h, 2)) for h in rng.uniform(1.5, 1.95, 2))


def make_scene(rng: np.random.Generator, dist: tuple[float, float], facing_jitter: float = 0.25) -> Scene:
    """Actor and reactor `dist` metres apart, roughly facing each other."""
    ha, hr = _heights(rng)
    pa = rng.uniform(-1.0, 1.0, 2)
    ya = rng.uniform(-np.pi, np.pi)
    d = rng.uniform(*dist)
    direction = ya + rng.normal(0, 0.12)
    pr = pa + d * np.array([np.sin(direction), np.cos(direction)])
    yr = direction + np.pi + rng.normal(0, facing_jitter)
    ya = ya + rng.normal(0, facing_jitter * 0.5)
    actor = Person(ha, pa, ya, T_MAX, rng)
    reactor = Person(hr, pr, yr, T_MAX, rng)
    return Scene(actor, reactor, rng)


def _head(p: Person) -> np.ndarray:
    pos, _ = p.fk()
    return pos[:, p.skel.index("head")]


def _finish_gaze(sc: Scene, actor_target=None, actor_w=None, reactor_target=None, reactor_w=None) -> None:
    """Both look at each other unless a script says where else to look."""
    a, r = sc.actor, sc.reactor
    ha, hr = _head(a), _head(r)
    for p, other_head, tgt, w in ((a, hr, actor_target, actor_w), (r, ha, reactor_target, reactor_w)):
        base = np.full(sc.T, sc.rng.uniform(0.6, 0.95))
        if tgt is None:
            p.look_at(other_head, base)
        else:
            p.look_at(other_head * (1 - w[:, None]) + tgt * w[:, None], np.maximum(base, w))


def _square_up(sc: Scene, who: Person, other: Person, f0: int, dist: float, shift: float = 0.0, **kw) -> int:
    """Walk to `dist` metres in front of the other person (and `shift` to the side) and face them."""
    c, o = who.center(f0), other.center(other.free)  # where the other will stand
    u = (o - c) / max(np.linalg.norm(o - c), 1e-6)
    goal = o - u * dist + heading(float(yaw_of(u)) + np.pi / 2) * shift
    return who.walk_to(f0, goal[[0, 2]], float(yaw_of(u)), **kw)


def _wave_arm(p: Person, side: int, f0: int, dur: float, rng) -> int:
    """Raise the hand above the head and sway it side to side at ~2 Hz."""
    T = p.T
    f_up = f0 + rng.uniform(0.55, 0.8) * FPS
    f_off = f_up + dur * FPS
    f_end = f_off + rng.uniform(0.4, 0.6) * FPS
    w = ramp(T, f0, f_up, f_off, f_end)
    t = np.arange(T) / FPS
    sway = rng.uniform(0.06, 0.11) * np.sin(2 * np.pi * rng.uniform(1.6, 2.4) * t)
    local = np.stack([0.2 + sway, np.full(T, rng.uniform(0.5, 0.56)), np.full(T, 0.12)], -1)
    target = p.body_point(local, side)
    p.reach(side, target, w, pole_local=(1.0, -0.6, -0.1))
    return int(f_end)


def wave(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    cue = int(rng.uniform(0.6, 1.5) * FPS)
    resp = cue + sc.delay()
    a.prepare(), r.prepare()
    end_a = _wave_arm(a, RIGHT if rng.random() < 0.7 else LEFT, cue, rng.uniform(1.2, 2.2), rng)
    side_r = RIGHT if rng.random() < 0.7 else LEFT
    end_r = _wave_arm(r, side_r, resp, rng.uniform(1.2, 2.2), rng)
    sc.meta["hand"] = "right" if side_r == RIGHT else "left"
    sc.mark(cue, resp)
    sc.end = max(end_a, end_r) + int(rng.uniform(0.5, 1.2) * FPS)
    _finish_gaze(sc)


def _arm(p: Person, side: int) -> tuple[np.ndarray, float]:
    """Rest shoulder position (body frame) and arm length (shoulder to wrist)."""
    sk, name = p.skel, ("left", "right")[side]
    sh = sk.index(f"{name}_shoulder")
    length = np.linalg.norm(sk.offsets[sh + 2]) + np.linalg.norm(sk.offsets[sh + 4])
    return sk.rest[sh], float(length)


def _contact_plan(sc: Scene, height: float, k: float, side: int = RIGHT) -> tuple[float, float]:
    """Pelvis distance at which both same-side wrists reach a point at `height` with arms at k of their length.

    Returns (distance, fraction of it from the actor). Facing each other, the actor's right
    shoulder and the reactor's right shoulder lie on opposite sides of the line between them.
    """
    fwd = []
    for p in (sc.actor, sc.reactor):
        sh, length = _arm(p, side)
        h = np.sqrt(max((k * length) ** 2 - (height - sh[1]) ** 2, 0.01))
        fwd.append(np.sqrt(max(h * h - sh[0] ** 2, 0.01)))
    return fwd[0] + fwd[1], fwd[0] / (fwd[0] + fwd[1])


def _meeting(sc: Scene, height: float, frac: float, side: int = RIGHT) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the contact point between both people's same-side shoulders, and the unit vector actor->reactor."""
    a, r = sc.actor, sc.reactor
    pa, _ = a.fk()
    pr, _ = r.fk()
    name = ("left", "right")[side] + "_shoulder"
    sa, sr = pa[:, a.skel.index(name)], pr[:, r.skel.index(name)]
    m = sa + (sr - sa) * frac
    m[:, 1] = height
    u = r.root_pos - a.root_pos
    u[:, 1] = 0
    u /= np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-6)
    return m, u


def handshake(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    cue = int(rng.uniform(0.5, 1.2) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    height = rng.uniform(0.62, 0.66) * min(a.h, r.h)
    shake_d, frac = _contact_plan(sc, height, rng.uniform(0.9, 0.95))
    # the actor may take a step in while offering; the reactor closes the rest
    gap = sc.gap()
    a_goal = rng.uniform(0.0, 0.4) * max(gap - shake_d, 0.0)
    if a_goal > 0.15:
        _square_up(sc, a, r, cue, gap - a_goal)
    arrive = _square_up(sc, r, a, resp, shake_d, step_len=rng.uniform(0.45, 0.6))
    arrive = max(arrive, resp + int(0.6 * FPS))
    a.prepare(), r.prepare()
    T = sc.T
    m, u = _meeting(sc, height, frac)
    t = np.arange(T) / FPS
    shake_start = arrive + int(0.1 * FPS)
    shake_len = rng.uniform(1.0, 1.6)
    shake_end = shake_start + int(shake_len * FPS)
    pump = rng.uniform(0.025, 0.045) * np.sin(2 * np.pi * rng.uniform(2.0, 3.0) * (t - shake_start / FPS))
    pump *= (np.arange(T) >= shake_start) & (np.arange(T) < shake_end)
    m = m + np.outer(pump, [0, 1, 0])
    release = shake_end + int(rng.uniform(0.5, 0.8) * FPS)
    # the actor's offered hand: in front at waist height, drifting to the meeting point
    offer = a.body_point(np.array([0.12, -0.42, 0.34]), RIGHT)
    g = min_jerk((np.arange(T) - (arrive - 0.6 * FPS)) / (0.6 * FPS))[:, None]
    a_target = offer * (1 - g) + (m - 0.045 * u) * g
    a.reach(RIGHT, a_target, ramp(T, cue, cue + 0.5 * FPS, shake_end, release))
    r.reach(RIGHT, m + 0.045 * u, ramp(T, arrive - 0.7 * FPS, arrive, shake_end, release))
    sc.meta["contact_frames"] = [int(arrive), int(shake_end)]
    sc.end = release + int(rng.uniform(0.4, 1.0) * FPS)
    _finish_gaze(sc)


def high_five(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    side = RIGHT if rng.random() < 0.75 else LEFT
    cue = int(rng.uniform(0.5, 1.2) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    top = max(_arm(p, side)[0][1] for p in (a, r))  # above the taller one's shoulder too
    height = max(rng.uniform(0.93, 0.98) * min(a.h, r.h), top + rng.uniform(0.06, 0.1))
    hf_d, frac = _contact_plan(sc, height, rng.uniform(0.82, 0.9), side)
    arrive = resp + int(0.5 * FPS)
    if abs(sc.gap() - hf_d) > 0.08:
        arrive = max(arrive, _square_up(sc, r, a, resp, hf_d, step_len=rng.uniform(0.45, 0.6)))
    a.prepare(), r.prepare()
    T = sc.T
    m, u = _meeting(sc, height, frac, side)
    hit = arrive + int(rng.uniform(0.15, 0.35) * FPS)
    after = hit + int(rng.uniform(0.15, 0.25) * FPS)
    drop = after + int(rng.uniform(0.4, 0.6) * FPS)
    # both hold a raised palm, then swing it into the meeting point
    for p, start, sgn in ((a, cue, -1), (r, resp, 1)):
        raised = p.body_point(np.array([0.16, 0.42, 0.16]), side)
        g = min_jerk((np.arange(T) - (hit - 0.25 * FPS)) / (0.25 * FPS))[:, None]
        g = g * (1 - min_jerk((np.arange(T) - after) / (0.3 * FPS)))[:, None]
        tgt = raised * (1 - g) + (m + sgn * 0.03 * u) * g
        p.reach(side, tgt, ramp(T, start, start + 0.6 * FPS, after, drop), pole_local=(1.0, -0.7, -0.3))
    sc.meta["contact_frames"] = [int(hit), int(after)]
    sc.meta["hand"] = "right" if side == RIGHT else "left"
    sc.end = drop + int(rng.uniform(0.4, 1.0) * FPS)
    _finish_gaze(sc)


def push(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    push_d = 0.17 * (a.h + r.h) * rng.uniform(0.95, 1.05)
    start = int(rng.uniform(0.3, 0.8) * FPS)
    arrive = _square_up(sc, a, r, start, push_d, step_len=rng.uniform(0.45, 0.6))
    contact = max(arrive, start + int(0.5 * FPS)) + int(rng.uniform(0.1, 0.3) * FPS)
    resp = contact + sc.delay()
    sc.mark(contact, resp)
    # the reactor is knocked back: the pelvis goes first, two or three quick steps catch it
    back = -heading(sc.toward(r, a))
    r_yaw = r.yaw(resp)
    dist = rng.uniform(0.35, 0.6) * r.s
    c = r.center(resp)
    settle = r.walk_to(
        resp + 2, (c + back * dist)[[0, 2]], r_yaw, step_len=0.5, period=0.3, face_yaw=r_yaw, clearance=0.05
    )
    recover_to = c + back * dist * rng.uniform(0.45, 0.7)
    done = r.walk_to(
        settle + int(rng.uniform(0.3, 0.6) * FPS), recover_to[[0, 2]], r_yaw, step_len=0.35, face_yaw=r_yaw
    )
    jolt = ramp(T, resp, resp + 0.25 * FPS, resp + 0.35 * FPS, settle + 0.3 * FPS)
    r.pelvis_off += back[None] * (0.12 * r.s * jolt)[:, None]
    r.pelvis_tilt[:, 0] += -0.25 * jolt
    r.add("spine2", 0, -0.15 * jolt)
    r.add("neck", 0, 0.25 * jolt)
    a.prepare(), r.prepare()
    # arms fly out for balance
    for side in (LEFT, RIGHT):
        r.reach(side, r.body_point(np.array([0.45, -0.05, 0.15]), side), 0.9 * jolt, pole_local=(0.3, -1.0, -0.5))
    pr, rr = r.fk()
    w = ramp(T, contact - 0.45 * FPS, contact, resp + 0.25 * FPS, resp + 0.75 * FPS)
    for side in (LEFT, RIGHT):
        # the actor's left hand lands on the reactor's right side of the chest, and vice versa
        chest = r.body_point(np.array([0.1, 0.02, 0.13]), 1 - side, pr, rr)
        a.reach(side, chest, w, pole_local=(0.4, -1.0, -0.4))
    sc.meta["contact_frames"] = [int(contact), int(resp)]
    sc.end = done + int(rng.uniform(0.5, 1.0) * FPS)
    _finish_gaze(sc)


def bow(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    cue = int(rng.uniform(0.5, 1.5) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    _, end_a = a.bow(cue, rng.uniform(0.7, 1.0), rng.uniform(0.6, 0.9), rng.uniform(0.4, 1.0), rng.uniform(0.6, 0.9))
    _, end_r = r.bow(resp, rng.uniform(0.7, 1.0), rng.uniform(0.6, 0.9), rng.uniform(0.4, 1.0), rng.uniform(0.6, 0.9))
    a.prepare(), r.prepare()
    if rng.random() < 0.4:  # hands together in front, as in a formal bow
        for p in (a, r):
            for side in (LEFT, RIGHT):
                p.reach(
                    side,
                    p.body_point(np.array([0.02, -0.42, 0.2]), LEFT),
                    np.full(sc.T, 0.8),
                    pole_local=(1.0, -1.0, -0.5),
                )
    sc.end = max(end_a, end_r) + int(rng.uniform(0.6, 1.2) * FPS)
    _finish_gaze(sc)


def _keyframed(p: Person, side: int, f0: int, f1: int, rng, box, hold=(0.35, 0.8)) -> np.ndarray:
    """Wrist targets hopping between random chest-frame keyframes in `box` with min-jerk moves."""
    T = p.T
    lo, hi = np.array(box[0]), np.array(box[1])
    local = np.tile(rng.uniform(lo, hi), (T, 1))
    f = f0
    while f < f1:
        n = int(rng.uniform(*hold) * FPS)
        nxt = rng.uniform(lo, hi)
        g = min_jerk((np.arange(T) - f) / n)[:, None]
        local = local * (1 - g) + nxt * g
        f += n
    return p.body_point(local, side)


def _nods(p: Person, f0: int, count: int, rng) -> int:
    T = p.T
    f = np.arange(T)
    nod = np.zeros(T)
    for _ in range(count):
        n = int(rng.uniform(0.35, 0.55) * FPS)
        nod += rng.uniform(0.12, 0.22) * np.sin(np.pi * np.clip((f - f0) / n, 0, 1))
        f0 += n
    p.add("neck", 0, nod)
    return f0


def hug(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    cue = int(rng.uniform(0.4, 1.0) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    # pelvises end this far apart; each leans in over the feet so the chests meet
    lean = 0.06
    hug_d = 0.075 * (a.h + r.h) + 2 * lean - 0.05 + rng.uniform(-0.02, 0.02)  # - 0.05: what _balance() takes back
    # a little off-centre, so that the feet interleave instead of meeting toe to toe
    shift = rng.choice([-1.0, 1.0]) * 0.09 * 0.5 * (a.s + r.s)
    gap = sc.gap()
    if gap - hug_d > 0.6 and rng.random() < 0.7:
        _square_up(sc, a, r, cue, gap - rng.uniform(0.3, 0.5) * (gap - hug_d))
    arrive = _square_up(sc, r, a, resp, hug_d, shift=shift, step_len=rng.uniform(0.4, 0.55))
    hold_end = arrive + int(rng.uniform(1.0, 1.8) * FPS)
    release = hold_end + int(0.5 * FPS)
    in_hug = ramp(T, arrive - 0.4 * FPS, arrive, hold_end, release)
    for p, other in ((a, r), (r, a)):
        u = heading(sc.toward(p, other, T - 1))
        p.pelvis_off += u[None] * (lean * in_hug)[:, None]
        p.add("spine2", 0, 0.08 * in_hug)
    step_back = r.walk_to(
        release,
        (r.center(release) + heading(sc.toward(a, r, T - 1)) * 0.35 * r.s)[[0, 2]],
        r.yaw(release),
        face_yaw=r.yaw(release),
    )
    a.prepare(), r.prepare()
    pa, ra = a.fk()
    pr, rr = r.fk()
    high_is_actor = rng.random() < 0.5  # one hugs over the shoulders, the other around the waist
    for p, other, po, ro, start in ((a, r, pr, rr, cue), (r, a, pa, ra, resp)):
        high = (p is a) == high_is_actor
        y = 0.1 if high else -0.12
        open_w = ramp(T, start, start + 0.5 * FPS, arrive - 0.4 * FPS, arrive)
        around = ramp(T, arrive - 0.5 * FPS, arrive, hold_end, release)
        pat = 0.03 * np.sin(2 * np.pi * 2.0 * np.arange(T) / FPS) * (rng.random() < 0.5)
        for side in (LEFT, RIGHT):
            wide = p.body_point(np.array([0.42, 0.02, 0.3]), side)
            # my left hand goes around the other's right side, behind the back
            behind = other.body_point(np.array([0.12, y, -0.16]), 1 - side, po, ro)
            if side == RIGHT:
                behind = behind + np.outer(pat, [0, 1, 0])
            tgt = wide * (1 - around[:, None]) + behind * around[:, None]
            p.reach(side, tgt, np.maximum(open_w, around), pole_local=(1.0, -0.4, -0.2))
    sc.meta["contact_frames"] = [int(arrive), int(hold_end)]
    sc.meta["over_shoulders"] = "actor" if high_is_actor else "reactor"
    sc.end = max(step_back, release) + int(rng.uniform(0.4, 0.9) * FPS)
    # heads turn aside, past the other's shoulder
    side_a = a.body_point(np.array([0.5, 0.25, 0.6]), RIGHT)
    side_r = r.body_point(np.array([0.5, 0.25, 0.6]), RIGHT)
    _finish_gaze(sc, side_a, in_hug, side_r, in_hug)


def punch(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    side = RIGHT if rng.random() < 0.7 else LEFT
    _, arm = _arm(a, side)
    fight_d = float(np.clip(arm * rng.uniform(1.35, 1.55) + 0.1, 0.75, 1.1))
    start = int(rng.uniform(0.2, 0.6) * FPS)
    ready = start + int(0.6 * FPS)
    if abs(sc.gap() - fight_d) > 0.1:
        ready = max(ready, _square_up(sc, a, r, start, fight_d))
    cue = ready + int(rng.uniform(0.1, 0.4) * FPS)  # the wind-up starts
    windup = rng.uniform(0.3, 0.4) * FPS
    hit = cue + windup + rng.uniform(0.18, 0.25) * FPS
    back = hit + rng.uniform(0.1, 0.2) * FPS
    done = back + 0.35 * FPS
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    variant = rng.choice(["block", "dodge", "duck", "lean_back"])
    sc.meta["variant"] = str(variant)
    evade = ramp(T, resp, resp + 0.22 * FPS, done + 0.1 * FPS, done + 0.6 * FPS)
    toward_a = heading(sc.toward(r, a, T - 1))
    lateral = heading(sc.toward(r, a, T - 1) + np.pi / 2) * rng.choice([-1.0, 1.0])
    if variant == "dodge":
        r.pelvis_off += lateral[None] * (0.1 * r.s * evade)[:, None]
        # a positive z hinge tilts the trunk to the body's right; lean the way the hips go
        lean = -0.2 if lateral @ heading(r.yaw(0) + np.pi / 2) > 0 else 0.2
        for name in ("spine1", "spine2", "spine3"):
            r.add(name, 2, lean * evade)
    elif variant == "duck":
        r.pelvis_off[:, 1] -= 0.16 * r.s * evade
        r.add("spine2", 0, 0.3 * evade)
        r.add("spine3", 0, 0.2 * evade)
    elif variant == "lean_back":
        r.pelvis_off -= toward_a[None] * (0.08 * r.s * evade)[:, None]
        r.pelvis_tilt[:, 0] -= 0.12 * evade
        r.add("spine2", 0, -0.2 * evade)
        r.add("spine3", 0, -0.15 * evade)
    a.prepare(), r.prepare()
    guard_a = ramp(T, start, start + 0.5 * FPS, done + 0.3 * FPS, done + 0.8 * FPS)
    guard_r = ramp(T, resp, resp + 0.25 * FPS, done + 0.3 * FPS, done + 0.8 * FPS) if variant == "block" else None
    if guard_r is not None:
        for s_ in (LEFT, RIGHT):
            r.reach(s_, r.body_point(np.array([0.08, 0.3, 0.22]), s_), guard_r, pole_local=(0.5, -1.0, 0.3))
    pr, _ = r.fk()
    head0 = pr[int(cue), r.skel.index("head")]
    for s_ in (LEFT, RIGHT):
        guard = a.body_point(np.array([0.12, 0.12, 0.25]), s_)
        if s_ != side:
            a.reach(s_, guard, guard_a, pole_local=(0.5, -1.0, 0.0))
            continue
        pa, _ = a.fk()
        sh = pa[:, a.skel.index(("left", "right")[side] + "_shoulder")]
        aim = head0 if variant != "block" else pr[int(hit), r.skel.index(("right", "left")[side] + "_wrist")]
        d = aim - sh
        dist = np.linalg.norm(d, axis=-1, keepdims=True)
        fist = sh + d / dist * np.minimum(dist - 0.12, 0.97 * arm)  # stops short of the face
        cocked = a.body_point(np.array([0.16, 0.05, 0.05]), s_)
        f = np.arange(T)
        g_wind = min_jerk((f - cue) / windup)[:, None]
        g_hit = (
            min_jerk((f - (hit - 0.2 * FPS)) / (0.2 * FPS))[:, None] * (1 - min_jerk((f - back) / (0.3 * FPS)))[:, None]
        )
        tgt = guard * (1 - g_wind) + cocked * g_wind
        tgt = tgt * (1 - g_hit) + fist * g_hit
        a.reach(s_, tgt, guard_a, pole_local=(0.6, -1.0, -0.2))
    sc.meta["contact_frames"] = [int(hit), int(back)] if variant == "block" else []
    sc.end = int(done + rng.uniform(0.8, 1.3) * FPS)
    _finish_gaze(sc)


def walk_at(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    cue = int(rng.uniform(0.3, 0.9) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    u = r.center(0) - a.center(0)
    gap = float(np.linalg.norm(u))
    u /= gap
    variant = "aside" if rng.random() < 0.6 else "back"
    sc.meta["variant"] = variant
    to_a = float(yaw_of(-u))
    if variant == "aside":
        goal = a.center(0) + u * (gap + rng.uniform(0.6, 1.0))
        end_a = a.walk_path(cue, [goal[[0, 2]]], float(yaw_of(u)), step_len=rng.uniform(0.45, 0.55), period=0.55)
        lat = heading(to_a + np.pi / 2) * rng.choice([-1.0, 1.0]) * rng.uniform(0.55, 0.75) * r.s
        moved = r.walk_to(resp, (r.center(0) + lat)[[0, 2]], to_a, face_yaw=to_a, period=0.42)
        # then watch them go
        end_r = r.turn_to(moved + int(0.6 * FPS), float(yaw_of(goal - r.center(moved))))
    else:
        goal = a.center(0) + u * (gap - rng.uniform(0.55, 0.75))
        end_a = a.walk_path(cue, [goal[[0, 2]]], float(yaw_of(u)), step_len=rng.uniform(0.4, 0.5), period=0.55)
        end_r = r.walk_to(
            resp, (r.center(0) + u * rng.uniform(0.5, 0.8) * r.s)[[0, 2]], to_a, face_yaw=to_a, period=0.45
        )
    a.prepare(), r.prepare()
    sc.end = max(end_a, end_r) + int(rng.uniform(0.5, 1.0) * FPS)
    _finish_gaze(sc)


def walk_past(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    cue = int(rng.uniform(0.2, 0.7) * FPS)
    u = r.center(0) - a.center(0)
    u /= np.linalg.norm(u)
    n = heading(float(yaw_of(u)) + np.pi / 2) * rng.choice([-1.0, 1.0])
    beside = r.center(0) + n * rng.uniform(0.9, 1.3)
    beyond = beside + u * rng.uniform(0.9, 1.5)
    mid = 0.5 * (a.center(0) + beside) + n * 0.3
    end_a = a.walk_path(
        cue, [mid[[0, 2]], beside[[0, 2]], beyond[[0, 2]]], float(yaw_of(u)), step_len=rng.uniform(0.5, 0.6)
    )
    a.prepare()
    pa, _ = a.fk()
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    # turn to keep facing them: once as they come by, once where they stop
    f1 = min(int((resp + end_a) / 2), T - 1)
    mid_turn = r.turn_to(resp + int(0.4 * FPS), float(yaw_of(pa[f1, 0] - r.center(0))))
    end_r = r.turn_to(max(mid_turn, end_a - int(0.3 * FPS)), float(yaw_of(beyond - r.center(0))))
    r.prepare()
    sc.meta["variant"] = "turn_to_face"
    sc.end = max(end_a, end_r) + int(rng.uniform(0.5, 1.0) * FPS)
    _finish_gaze(sc, reactor_target=_head(a), reactor_w=ramp(T, resp, resp + 0.25 * FPS))


def beckon(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    cue = int(rng.uniform(0.4, 1.0) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    side = RIGHT if rng.random() < 0.7 else LEFT
    near = rng.uniform(0.85, 1.15) * 0.5 * (a.s + r.s)
    end_r = _square_up(sc, r, a, resp, near, step_len=rng.uniform(0.45, 0.6))
    a.prepare(), r.prepare()
    f = np.arange(T)
    freq = rng.uniform(1.3, 1.8)
    dur = int(rng.integers(2, 4)) / freq * FPS  # whole curls, so the hand is open when it stops
    curl = 0.5 - 0.5 * np.cos(2 * np.pi * freq * (f - cue) / FPS)
    curl *= (f >= cue) & (f < cue + dur)
    local = np.stack([np.full(T, 0.14), -0.22 + 0.07 * curl, 0.36 - 0.12 * curl], -1)
    a.reach(side, a.body_point(local, side), ramp(T, cue - 0.3 * FPS, cue, cue + dur, cue + dur + 0.5 * FPS))
    sc.meta["hand"] = ("left", "right")[side]
    sc.end = max(end_r, int(cue + dur)) + int(rng.uniform(0.5, 1.0) * FPS)
    _finish_gaze(sc)


def point(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    cue = int(rng.uniform(0.4, 1.0) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    side = RIGHT if rng.random() < 0.5 else LEFT
    # a spot off to the pointing side, a few metres away
    to_a = sc.toward(r, a)
    for _ in range(30):  # somewhere the reactor must turn to see: well off both people's line of sight
        off = np.radians(rng.uniform(45, 100)) * (1 if side == LEFT else -1)
        spot = a.center(0) + heading(a.yaw(0) + off) * rng.uniform(2.5, 5.0)
        r_face = float(yaw_of(spot - r.center(0)))
        if abs(wrap(r_face - r.yaw(0))) > np.radians(50):
            break
    spot[1] = rng.uniform(0.0, 1.2)
    turn_frac = rng.uniform(0.6, 1.0)
    turned = r.turn_to(resp + int(rng.uniform(0.3, 0.6) * FPS), to_a + wrap(r_face - to_a) * turn_frac)
    a.prepare(), r.prepare()
    pa, _ = a.fk()
    sh = pa[:, a.skel.index(("left", "right")[side] + "_shoulder")]
    _, arm = _arm(a, side)
    d = spot - sh
    hold = rng.uniform(1.2, 2.0) * FPS
    a.reach(
        side,
        sh + 0.97 * arm * d / np.linalg.norm(d, axis=-1, keepdims=True),
        ramp(T, cue, cue + 0.45 * FPS, cue + hold, cue + hold + 0.5 * FPS),
        pole_local=(0.3, -1.0, -0.5),
    )
    spot_t = np.broadcast_to(spot, (T, 3))
    look_back = turned + int(rng.uniform(0.4, 0.9) * FPS)
    sc.meta["spot"] = [float(v) for v in spot]
    sc.meta["hand"] = ("left", "right")[side]
    sc.end = max(turned, int(cue + hold)) + int(rng.uniform(0.8, 1.4) * FPS)
    _finish_gaze(
        sc,
        spot_t,
        ramp(T, cue - 5, cue + 5, cue + hold, cue + hold + 15),
        spot_t,
        ramp(T, resp, resp + 0.3 * FPS, look_back, look_back + 0.5 * FPS),
    )


def talk(sc: Scene) -> None:
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    cue = int(rng.uniform(0.3, 0.8) * FPS)
    resp = cue + sc.delay()
    sc.mark(cue, resp)
    a_turn = cue + int(rng.uniform(1.8, 2.8) * FPS)
    r_turn = a_turn + int(rng.uniform(0.2, 0.5) * FPS)
    r_end = r_turn + int(rng.uniform(1.6, 2.4) * FPS)
    _nods(r, resp, int(rng.integers(1, 3)), rng)  # the listener acknowledges
    _nods(a, r_turn + int(0.8 * FPS), 1, rng)
    a.prepare(), r.prepare()
    box = ((0.05, -0.32, 0.18), (0.3, 0.02, 0.36))
    for p, f0, f1 in ((a, cue, a_turn), (r, r_turn, r_end)):
        hands = (LEFT, RIGHT) if rng.random() < 0.5 else ((RIGHT,) if rng.random() < 0.6 else (LEFT,))
        for side in hands:
            p.reach(side, _keyframed(p, side, f0, f1, rng, box), 0.9 * ramp(T, f0, f0 + 0.35 * FPS, f1, f1 + 0.4 * FPS))
    sc.end = r_end + int(rng.uniform(0.4, 0.8) * FPS)
    _finish_gaze(sc)


def free(sc: Scene) -> None:
    """The actor moves about on their own; nothing asks for a reaction, so the reactor idles."""
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    f = int(rng.uniform(0.2, 0.6) * FPS)
    acts = []
    while f < T - 1.5 * FPS:
        act = rng.choice(["walk", "turn", "stretch", "gesture"])
        if act == "walk":
            for _ in range(10):  # somewhere nearby that keeps a metre from the reactor
                goal = a.center(f) + heading(rng.uniform(-np.pi, np.pi)) * rng.uniform(0.6, 1.5)
                if np.linalg.norm(goal - r.center(0)) > 1.2:
                    break
            else:
                continue
            f_end = a.walk_path(f, [goal[[0, 2]]], float(yaw_of(r.center(0) - goal)) + rng.normal(0, 0.6))
        elif act == "turn":
            f_end = a.turn_to(f, a.yaw(f) + rng.uniform(-1.5, 1.5))
        else:
            f_end = max(f, a.free) + int(rng.uniform(1.2, 2.0) * FPS)
        acts.append((str(act), int(max(f, 0)), int(f_end)))
        f = f_end + int(rng.uniform(0.2, 0.8) * FPS)
    a.prepare(), r.prepare()
    for act, f0, f1 in acts:
        if act == "stretch":
            for side in (LEFT, RIGHT):
                a.reach(
                    side,
                    a.body_point(np.array([0.15, 0.6, 0.05]), side),
                    ramp(T, f0, f0 + 0.6 * FPS, f1 - 0.5 * FPS, f1),
                    pole_local=(1.0, -0.3, -0.2),
                )
        elif act == "gesture":
            side = int(rng.integers(2))
            a.reach(
                side,
                _keyframed(a, side, f0, f1, rng, ((0.1, -0.3, 0.1), (0.4, 0.35, 0.4))),
                ramp(T, f0, f0 + 0.4 * FPS, f1 - 0.4 * FPS, f1),
            )
    sc.meta["actor_actions"] = [x[0] for x in acts]
    sc.end = T
    # the reactor glances at the actor now and then
    r_w = 0.3 + 0.6 * (np.sin(2 * np.pi * np.arange(T) / (rng.uniform(3, 6) * FPS) + rng.uniform(0, 6.3)) > 0)
    pa_head = _head(a)
    r.look_at(pa_head, gaussian_filter1d(r_w, 6.0))
    a.look_at(pa_head + np.einsum("tij,j->ti", a.root_rot, np.array([0.0, -0.2, 2.0])), np.full(T, 0.5))


def idle(sc: Scene) -> None:
    """Nobody does anything: both stand in place (sway and breathing only), now and then looking at each other.

    The planner sees its own stillness answered with stillness; without such clips a
    still actor is out of distribution and the reactor drifts.
    """
    rng, a, r = sc.rng, sc.actor, sc.reactor
    T = sc.T
    a.prepare(), r.prepare()
    sc.end = T
    for p, q in ((r, a), (a, r)):
        w = 0.3 + 0.6 * (np.sin(2 * np.pi * np.arange(T) / (rng.uniform(3, 7) * FPS) + rng.uniform(0, 6.3)) > 0)
        p.look_at(_head(q), gaussian_filter1d(w, 6.0))


# kind -> (script, start distance range in metres)
SCRIPTS = {
    "wave": (wave, (1.8, 3.0)),
    "handshake": (handshake, (1.3, 2.6)),
    "high_five": (high_five, (1.2, 2.4)),
    "push": (push, (1.2, 2.2)),
    "bow": (bow, (1.4, 2.6)),
    "hug": (hug, (1.2, 2.0)),
    "punch": (punch, (1.2, 2.2)),
    "walk_at": (walk_at, (2.3, 3.0)),
    "walk_past": (walk_past, (2.0, 2.6)),
    "beckon": (beckon, (2.0, 3.0)),
    "point": (point, (1.2, 2.5)),
    "talk": (talk, (1.2, 1.8)),
    "free": (free, (1.8, 3.0)),
    "idle": (idle, (1.0, 2.6)),
}
