"""Shared fixtures: models are built once per session in a private cache folder."""

from __future__ import annotations

import functools
import os
import signal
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


@functools.cache
def team_for(rows: int, cols: int):
    """The two-arm game of panda2 on a grid, once per session (models and conflicts cached in
    the session's cache folder)."""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.learning.game import build_team

    return build_team(load_shared_cell("panda2", rows, cols))


class ArmDistance:
    """The smallest distance between two arms' URDF collision geometries, computed with coal
    (Pinocchio's FCL) shape by shape: independent of lvibra's swept capsules and of python-fcl."""

    def __init__(self, team) -> None:
        import coal

        from lvibra.cell.shared import load_shared_cell

        spec = load_shared_cell("panda2", team.layout.rows, team.layout.cols)
        self.robots = [Robot(c) for c in spec.arm_cells]
        self.geometries = [[o.geometry for o in r.collision_model.geometryObjects] for r in self.robots]
        self.coal = coal

    def __call__(self, q0, q1) -> float:
        coal = self.coal
        poses = [r.geometry_placements(q) for r, q in zip(self.robots, (q0, q1))]
        tfs = [[coal.Transform3s(p.rotation, p.translation) for p in side] for side in poses]
        request, best = coal.DistanceRequest(), float("inf")
        for ga, ta in zip(self.geometries[0], tfs[0]):
            for gb, tb in zip(self.geometries[1], tfs[1]):
                best = min(best, coal.distance(ga, ta, gb, tb, request, coal.DistanceResult()))
        return best


def interrupt_at(report: int):
    """A training run's progress callback that sends this process SIGINT (what Ctrl-C does) at
    its ``report``-th call."""
    calls = []

    def progress(_snapshot) -> None:
        calls.append(None)
        if len(calls) == report:
            os.kill(os.getpid(), signal.SIGINT)

    return progress
