"""Shared fixtures: models are built once per suite run in one cache folder, and the tests of a
file run in one pytest-xdist worker (so a file's module fixtures are built once)."""

from __future__ import annotations

import contextlib
import fcntl
import functools
import os
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

# Tests never touch the user's cache. Set here in the controlling process, before pytest-xdist
# starts its workers, so every worker of a run (and every command a test starts) shares it;
# .ci/run names its own folder.
os.environ.setdefault("LVIBRA_CACHE_DIR", tempfile.mkdtemp(prefix="lvibra-test-cache-"))
# The run's own folder beside it (the tests watch what lvibra writes into its cache): the
# workers' locks, and JAX's persistent compilation cache, read before JAX is first imported,
# so a program one worker (or a command a test starts) compiled is read back by the others.
RUN_DIR = Path(os.environ.setdefault("LVIBRA_TEST_RUN_DIR", tempfile.mkdtemp(prefix="lvibra-test-run-")))
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(RUN_DIR / "jax"))

from lvibra.cell.spec import load_cell  # noqa: E402 (after the environment above)
from lvibra.kinematics.robot import Robot  # noqa: E402
from lvibra.motion.build import build_motion_model  # noqa: E402


@functools.cache
def robot_for(cell: str, rows: int, cols: int) -> Robot:
    """One Robot per cell and grid for the whole session."""
    return Robot(load_cell(cell, rows, cols))


@functools.cache
def model_for(cell: str, rows: int, cols: int):
    """One motion model per cell and grid for the whole suite run: built once into the run's
    cache folder, read from it by every other worker (building, reusing and repairing the
    cache are tests of their own, in tests/motion/test_cache.py)."""
    return build_motion_model(load_cell(cell, rows, cols))


@pytest.fixture(scope="session")
def panda_model():
    return model_for("panda", 2, 2)


@pytest.fixture(scope="session")
def panda_robot():
    return robot_for("panda", 2, 2)


@contextlib.contextmanager
def built_once(name: str) -> Iterator[None]:
    """Hold the run's lock ``name``: a worker that needs what another is building (the 3x2
    game's conflicts take 25 s cold) waits for it and reads it from the cache, instead of
    building it a second time beside it."""
    RUN_DIR.mkdir(parents=True, exist_ok=True)
    with (RUN_DIR / f"{name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


@functools.cache
def team_for(rows: int, cols: int, cell: str = "panda2"):
    """The game of a shipped cell with several arms (panda2 unless told) on a grid, built once
    per suite run (models and conflicts in the run's cache folder; the other workers read them
    back)."""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.task.build import build_team

    with built_once(f"{cell}-{rows}x{cols}"):
        return build_team(load_shared_cell(cell, rows, cols))


SHARED_GROUPS = {"tests/scale/": "scale"}
"""Folders whose tests run in one worker together: the scale tests share one Ray instance."""


def _slow_file(item: pytest.Item) -> bool:
    marks = getattr(item.module, "pytestmark", [])
    return any(m.name == "slow" for m in (marks if isinstance(marks, list) else [marks]))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group every test by its file (its folder for SHARED_GROUPS) for ``--dist loadgroup``: a
    group runs whole in one worker, so a file's module-scoped fixtures (a training run, a
    campaign) are built once per run, not once per worker. The files marked slow as a whole
    go first (the longest work first, so the workers finish together; ``--no-loadscope-reorder``
    keeps this order instead of xdist's, which puts the files with the most tests first)."""
    root = config.rootpath
    for item in items:
        if any(item.iter_markers("xdist_group")):
            continue
        where = item.path.relative_to(root).as_posix()
        group = next((g for folder, g in SHARED_GROUPS.items() if where.startswith(folder)), where)
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: not _slow_file(item))  # stable: each file's own order is kept


class ArmDistance:
    """The smallest distance between two arms' URDF collision geometries, computed with coal
    (Pinocchio's FCL) shape by shape: independent of lvibra's swept capsules and of python-fcl.
    The pairs are asked nearest first by their bounding spheres (coal's ``aabb_center`` and
    ``aabb_radius``), and none whose spheres are farther apart than the best so far: the same
    minimum as asking every pair."""

    def __init__(self, team, cell: str = "panda2", pair: tuple[int, int] = (0, 1)) -> None:
        import coal

        from lvibra.cell.shared import load_shared_cell

        spec = load_shared_cell(cell, team.layout.rows, team.layout.cols)
        self.robots = [Robot(spec.arm_cells[k]) for k in pair]
        self.geometries = [[o.geometry for o in r.collision_model.geometryObjects] for r in self.robots]
        for side in self.geometries:
            for g in side:
                g.computeLocalAABB()
        self.centres = [np.array([g.aabb_center for g in side]) for side in self.geometries]
        self.radii = [np.array([g.aabb_radius for g in side]) for side in self.geometries]
        self.coal = coal

    def __call__(self, q0, q1) -> float:
        coal = self.coal
        frames = [np.array([p.homogeneous for p in r.geometry_placements(q)]) for r, q in zip(self.robots, (q0, q1))]
        turns, shifts = [f[:, :3, :3] for f in frames], [f[:, :3, 3] for f in frames]
        centres = [np.einsum("gij,gj->gi", turn, local) + shift
                   for turn, shift, local in zip(turns, shifts, self.centres)]
        bounds = np.linalg.norm(centres[0][:, None] - centres[1][None], axis=2) - self.radii[0][:, None] - self.radii[1][None]
        request, best = coal.DistanceRequest(), float("inf")
        for flat in np.argsort(bounds, axis=None):
            i, j = divmod(int(flat), bounds.shape[1])
            if bounds[i, j] >= best:
                break
            ta, tb = (coal.Transform3s(np.ascontiguousarray(turns[k][g]), shifts[k][g].copy()) for k, g in ((0, i), (1, j)))
            best = min(best, coal.distance(self.geometries[0][i], ta, self.geometries[1][j], tb, request,
                                           coal.DistanceResult()))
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
