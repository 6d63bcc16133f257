"""Fixture for the Python MuJoCo <-> MuJoCo WASM parity test (issue 5; the logic is humanx.policy.parity).

Steps humanoid.xml in Python MuJoCo for 300 control steps from a procedural push
clip (the policy's action mapping, no root assist, the clip's actor pushing) and
writes tests/integration/physics-parity.fixture.json, which
tests/integration/physics-parity.test.ts replays on MuJoCo WASM. Needs the
procedural data set (`humanx data`, seed 0).

Usage: python scripts/make-physics-parity-fixture.py [--data data/procedural/val.npz] [--clip-kind push] [--start 59] [--seed 1]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from humanx.policy.parity import make_fixture

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--xml", default=str(ROOT / "public" / "models" / "humanoid.xml"))
    p.add_argument("--data", default=str(ROOT / "data" / "procedural" / "val.npz"))
    p.add_argument("--clip-kind", default="push")
    p.add_argument("--start", type=int, default=59, help="clip frame to start from (generator 1.3's first push, 59 with "
                   "seed 1: the push lands while the reactor stumbles, 123 physics steps with reactor-actor contact)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=str(ROOT / "tests" / "integration" / "physics-parity.fixture.json"))
    a = p.parse_args()
    fx = make_fixture(Path(a.xml), Path(a.data), a.clip_kind, a.start, a.seed)
    Path(a.out).write_text(json.dumps(fx) + "\n")
    print(f"wrote {a.out} ({Path(a.out).stat().st_size / 1e3:.0f} kB): {fx['start']}, "
          f"{fx['actor_contact_physics_steps']} physics steps with reactor-actor contact, fallen at control step "
          f"{fx['fallen_at_step']}; engine {fx['engine']['mj_versionString']}")


if __name__ == "__main__":
    main()
