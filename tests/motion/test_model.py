"""The motion model: action semantics, the cache (hit, miss, invalidation), the tour."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.errors import CacheWarning
from lvibra.motion.build import build_motion_model
from lvibra.motion.cache import cache_key, cache_path
from tests.conftest import robot_for
from tests.limits import assert_within_limits


def test_shapes_and_semantics(panda_model):
    m = panda_model
    n = m.n_cells
    assert m.locations == ("home", "c0", "c1", "c2", "c3", "pack")
    assert m.move_s.shape == (n + 2, n)
    # moveTo the cell the arm is over costs nothing; every other move takes time.
    for j in range(n):
        assert m.move_s[1 + j][j] == 0.0
    assert np.all(np.delete(m.move_s.ravel(), [1 * n + 0, 2 * n + 1, 3 * n + 2, 4 * n + 3]) > 0)
    # A move and its reverse run the same joint line with symmetric limits: same time.
    for i in range(n):
        for j in range(n):
            assert m.move_s[1 + i][j] == pytest.approx(m.move_s[1 + j][i], abs=1e-9)
    for j, cell in enumerate(m.cell_names):
        a, f, c = m.assembles[j], m.assemble_fails[j], m.cleans[j]
        assert (a.start, a.end) == (cell, "pack")
        assert (f.start, f.end) == (cell, cell) and (c.start, c.end) == (cell, cell)
        assert [s.label for s in f.steps] == ["descend", "grasp", "lift"]
        assert [s.label for s in a.steps][:3] == ["descend", "grasp", "lift"]
        assert [s.label for s in a.steps][-3:] == ["place", "release", "lift"]
        # The successful assemble is the failed attempt plus the carry and the place.
        assert m.assemble_s[j] > m.assemble_fail_s[j] + m.move_s[-1][j]
        assert next(s.label for s in c.steps) == "descend" and [s.label for s in c.steps][-1] == "rise"
        assert sum(s.label == "wipe" for s in c.steps) == 2 * 2 + 1


def test_durations_include_dwells_and_are_whole_periods(panda_model):
    spec = load_cell("panda")
    for p in panda_model.primitives():
        for s in p.steps:
            assert s.duration / panda_model.period == pytest.approx(round(s.duration / panda_model.period), abs=1e-6)
    grasp = next(s for s in panda_model.assembles[0].steps if s.label == "grasp")
    assert grasp.duration == pytest.approx(spec.motion.grasp_dwell)


def test_tour_is_continuous_within_limits_and_covers_every_primitive(panda_model):
    tour = panda_model.tour()
    assert tour[0].start == "home"
    labels = {p.label for p in tour if p.action != "connect"}
    assert labels == {p.label for p in panda_model.primitives()}
    trajectory = panda_model.trajectory(tour)
    assert_within_limits(trajectory, panda_model.limits, *panda_model.position_limits)
    assert np.max(np.abs(np.diff(trajectory.q, axis=0))) < panda_model.limits.velocity.max() * trajectory.dt


def test_cache_hit_miss_and_invalidation(tmp_path):
    spec = load_cell("panda")
    first = build_motion_model(spec, cache_dir=tmp_path)
    assert not first.from_cache
    path = cache_path(spec, cache_key(spec), tmp_path)
    assert path.is_file()
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left no temporary behind

    second = build_motion_model(spec, cache_dir=tmp_path)
    assert second.from_cache
    assert np.array_equal(second.move_s, first.move_s)
    assert np.array_equal(second.location_q, first.location_q)
    assert np.array_equal(second.clean_s, first.clean_s)
    # The reloaded model reproduces the same sampled trajectories.
    a = first.trajectory([first.assembles[2]])
    b = second.trajectory([second.assembles[2]])
    assert np.array_equal(a.q, b.q) and a.segments == b.segments

    changed = dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, grasp_dwell=0.5))
    assert cache_key(changed) != cache_key(spec)
    third = build_motion_model(changed, cache_dir=tmp_path)
    assert not third.from_cache
    assert third.assemble_fail_s == pytest.approx(first.assemble_fail_s + 0.2)
    # The stale entry of the same cell and grid was replaced.
    assert [p.name for p in tmp_path.glob("panda-2x2-*.npz")] == [cache_path(changed, cache_key(changed), tmp_path).name]

    # A different grid is a different entry.
    assert cache_key(spec.with_grid(3, 3)) != cache_key(spec)


def test_damaged_cache_is_rebuilt(tmp_path):
    spec = load_cell("panda")
    build_motion_model(spec, cache_dir=tmp_path)
    path = cache_path(spec, cache_key(spec), tmp_path)
    path.write_bytes(b"not an npz")
    with pytest.warns(CacheWarning, match="damaged cache entry"):
        model = build_motion_model(spec, cache_dir=tmp_path)
    assert not model.from_cache
    assert build_motion_model(spec, cache_dir=tmp_path).from_cache


def test_location_q_puts_the_tool_at_location_xyz(panda_model):
    robot = robot_for("panda", 2, 2)
    for q, xyz in zip(panda_model.location_q, panda_model.location_xyz, strict=True):
        assert np.linalg.norm(robot.tool_pose(q).translation - xyz) <= 1e-3


def test_same_inputs_build_the_same_model_bit_for_bit(panda_model):
    again = build_motion_model(load_cell("panda"), cache=False)
    assert np.array_equal(again.location_q, panda_model.location_q)
    assert np.array_equal(again.move_s, panda_model.move_s)
    a = again.trajectory(again.tour()[:6])
    b = panda_model.trajectory(panda_model.tour()[:6])
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qdd, b.qdd)
