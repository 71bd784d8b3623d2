"""Shared fixtures: models are built once per session in a private cache folder."""

from __future__ import annotations

import functools
import os
import tempfile

import pytest

# Tests never touch the user's cache.
os.environ.setdefault("LVIBRA_CACHE_DIR", tempfile.mkdtemp(prefix="lvibra-test-cache-"))

from lvibra.cell.spec import load_cell  # noqa: E402
from lvibra.kinematics.robot import Robot  # noqa: E402
from lvibra.motion.build import build_motion_model  # noqa: E402


@functools.cache
def robot_for(cell: str, rows: int, cols: int) -> Robot:
    """One Robot per cell and grid for the whole session."""
    return Robot(load_cell(cell, rows, cols))


@functools.cache
def model_for(cell: str, rows: int, cols: int):
    """One motion model per cell and grid for the whole session (built without the cache)."""
    return build_motion_model(load_cell(cell, rows, cols), cache=False)


@pytest.fixture(scope="session")
def panda_model():
    return model_for("panda", 2, 2)


@pytest.fixture(scope="session")
def panda_robot():
    return robot_for("panda", 2, 2)
