"""v_r and path lengths of the robot's shapes and joint frames, checked by finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.collision.surface import point_speeds, robot_speed
from tests.conftest import robot_for


def _surface_points(world, q, rng_points):
    """World positions of fixed sample points on the surface of every moving shape."""
    placements = world.robot.geometry_placements(q)
    out = []
    for shape, local in zip(world.moving, rng_points, strict=True):
        m = placements[shape.geometry_index]
        out.append(local @ m.rotation.T + m.translation)
    return np.concatenate(out)


def _sample_surfaces(world, rng, per_shape=200):
    """Points on the surface of each shape, in the shape's frame: sphere-swept segments."""
    points = []
    for shape in world.moving:
        g = shape.geometry
        half = 0.5 * g.lz if hasattr(g, "lz") else 0.0
        along = rng.uniform(-half, half, per_shape)
        direction = rng.normal(size=(per_shape, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        points.append(np.column_stack([np.zeros(per_shape), np.zeros(per_shape), along]) + g.radius * direction)
    return points


def test_robot_speed_matches_finite_differences_of_forward_kinematics():
    robot = robot_for("panda", 2, 2)
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(10):
        q = robot.home + rng.normal(0, 0.3, robot.dof)
        qd = rng.normal(0, 1.0, robot.dof)
        speeds = point_speeds(robot, q, qd)
        tool_fd = np.linalg.norm(robot.tool_pose(q + h * qd).translation - robot.tool_pose(q - h * qd).translation) / (2 * h)
        assert speeds[-1] == pytest.approx(tool_fd, rel=1e-5)
        assert robot_speed(robot, q, qd) == pytest.approx(speeds.max())


def test_surface_speed_bounds_every_point_of_the_shapes_and_is_close_to_the_fastest():
    """Central differences of 3200 points on the Panda's shapes: none moves faster than
    surface_speed, the fastest within 10 % of it (the bound adds |w| r at the segment end)."""
    from lvibra.collision.surface import surface_speed
    from lvibra.collision.world import CollisionWorld

    robot = robot_for("panda", 2, 2)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(3)
    surfaces = _sample_surfaces(world, rng)
    h = 1e-6
    for _ in range(8):
        q = robot.home + rng.normal(0, 0.3, robot.dof)
        qd = rng.normal(0, 1.0, robot.dof)
        fd = np.linalg.norm(_surface_points(world, q + h * qd, surfaces) - _surface_points(world, q - h * qd, surfaces), axis=1) / (2 * h)
        bound = surface_speed(world, q, qd)
        assert fd.max() <= bound * (1 + 1e-6)
        assert fd.max() >= 0.9 * bound


def test_surface_path_length_bounds_the_path_of_every_point():
    from lvibra.collision.surface import surface_path_length
    from lvibra.collision.world import CollisionWorld

    robot = robot_for("panda", 2, 2)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(4)
    surfaces = _sample_surfaces(world, rng)
    for _ in range(5):
        q0 = robot.home + rng.normal(0, 0.3, robot.dof)
        d = rng.normal(0, 0.05, robot.dof)
        fine = [q0 + s * d for s in np.linspace(0, 1, 200)]
        paths = np.zeros(sum(len(p) for p in surfaces))
        previous = _surface_points(world, fine[0], surfaces)
        for q in fine[1:]:
            current = _surface_points(world, q, surfaces)
            paths += np.linalg.norm(current - previous, axis=1)
            previous = current
        bound = surface_path_length(world, [q0 + s * d for s in np.linspace(0, 1, 5)])
        assert paths.max() <= bound * (1 + 1e-3)
        assert paths.max() >= 0.9 * bound
