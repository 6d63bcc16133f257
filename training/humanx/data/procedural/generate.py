"""One clip from (kind, seed): the scene, the script, trimming, the Clip record."""

from __future__ import annotations

import zlib

import numpy as np

from ..clip import Clip
from .kinds import SCRIPTS, T_MAX, T_MIN, make_scene
from .prompts import texts_for

GENERATOR_VERSION = "procedural-1.3"  # 1.1: the idle kind; 1.2: the pelvis balances on the stance foot; 1.3: so does the whole body's zero-moment point (motion.py)
KINDS = tuple(SCRIPTS)


def clip_rng(kind: str, seed: int) -> np.random.Generator:
    # crc32, not hash(): Python salts str hashes per process
    return np.random.default_rng([zlib.crc32(kind.encode()), int(seed)])


def generate_clip(kind: str, seed: int) -> Clip:
    """A synthetic two-person clip of `kind`; the same (kind, seed) always gives the same clip."""
    if kind not in SCRIPTS:
        raise ValueError(f"unknown interaction kind {kind!r}; known: {', '.join(KINDS)}")
    rng = clip_rng(kind, seed)
    script, dist = SCRIPTS[kind]
    sc = make_scene(rng, dist)
    script(sc)
    T = int(np.clip(sc.end, T_MIN, T_MAX))
    out = [p.finalize() for p in (sc.actor, sc.reactor)]
    pos, ang, rpos, rrot = (np.stack([o[i][:T] for o in out], 1).astype(np.float32) for i in range(4))
    meta = {"seed": int(seed), "generator": GENERATOR_VERSION, **sc.meta}
    return Clip(
        positions=pos,
        texts=texts_for(kind, rng),
        kind=kind,
        source="procedural",
        heights=(sc.actor.h, sc.reactor.h),
        angles=ang,
        root_pos=rpos,
        root_rot=rrot,
        meta=meta,
    )
