"""The two-person clip: what every data source produces and every consumer reads.

A clip holds world joint positions of both people at 30 fps, Y-up, metres,
22 joints in the DESIGN.md order; person 0 is the actor, person 1 the reactor.
Sources that know joint angles (the procedural generator, BVH) also fill
`angles`/`root_pos`/`root_rot`, which the tracking policy uses as a reference.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..body import JOINT_NAMES

FPS = 30
ACTOR, REACTOR = 0, 1


class DataError(ValueError):
    """A malformed or truncated input file; the message names the file and the problem."""


@dataclass
class Clip:
    positions: np.ndarray  # (T, 2, 22, 3) float32, world, Y-up
    texts: list[str]  # paraphrases describing the reaction (may be empty: unconstrained)
    kind: str  # interaction kind, e.g. "handshake"; "unknown" for real data without labels
    source: str = "procedural"  # "procedural", "interhuman", "bvh"
    heights: tuple[float, float] = (1.70, 1.70)
    angles: np.ndarray | None = None  # (T, 2, 22, 3) hinge angles (row 0 unused), radians
    root_pos: np.ndarray | None = None  # (T, 2, 3)
    root_rot: np.ndarray | None = None  # (T, 2, 3, 3)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = self.positions
        if p.ndim != 4 or p.shape[1:] != (2, len(JOINT_NAMES), 3):
            raise DataError(f"clip positions must be (T, 2, 22, 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise DataError("clip positions contain NaN or inf")

    @property
    def frames(self) -> int:
        return self.positions.shape[0]


ARRAYS = ("positions", "angles", "root_pos", "root_rot")  # a clip's per-frame arrays (time first)


def save_clips(path: Path, clips: list[Clip]) -> None:
    """Many clips in one .npz: arrays concatenated along time, an offsets index, JSON metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = np.array([c.frames for c in clips], dtype=np.int64)
    out: dict[str, np.ndarray] = {"lengths": lengths}
    for name in ARRAYS:
        if all(getattr(c, name) is not None for c in clips):
            out[name] = np.concatenate([getattr(c, name).astype(np.float32) for c in clips])
    meta = [
        {"texts": c.texts, "kind": c.kind, "source": c.source, "heights": list(c.heights), "meta": c.meta}
        for c in clips
    ]
    out["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **out)


def load_clips(path: Path) -> list[Clip]:
    path = Path(path)
    try:
        z = np.load(path)
        lengths = z["lengths"]
        meta = json.loads(bytes(z["meta_json"]).decode())
        arrays = {n: z[n] for n in ARRAYS if n in z.files}
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except Exception as e:  # zip/pickle/json errors all mean the same to the user
        raise DataError(f"{path}: not a clip archive ({type(e).__name__}: {e})") from None
    starts = np.concatenate([[0], np.cumsum(lengths)])
    clips = []
    for i, m in enumerate(meta):
        s, e = starts[i], starts[i + 1]
        clips.append(
            Clip(
                positions=arrays["positions"][s:e],
                texts=m["texts"],
                kind=m["kind"],
                source=m["source"],
                heights=tuple(m["heights"]),
                angles=arrays["angles"][s:e] if "angles" in arrays else None,
                root_pos=arrays["root_pos"][s:e] if "root_pos" in arrays else None,
                root_rot=arrays["root_rot"][s:e] if "root_rot" in arrays else None,
                meta=m["meta"],
            )
        )
    return clips
