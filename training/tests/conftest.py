"""Fixtures shared by the tracking-policy tests: the shipped body's policy spec and MuJoCo model (one per module,
as a test may change its model)."""

from __future__ import annotations

import mujoco
import pytest

from humanx.cli import MODELS_DIR
from humanx.policy.spec import load_spec

XML = MODELS_DIR / "humanoid.xml"


@pytest.fixture(scope="module")
def spec():
    return load_spec(XML)


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(XML))
