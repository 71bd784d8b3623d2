"""The surface speed and path length (collision.surface) are, bit for bit, the plain numpy
computation they replaced (kept below as the reference): the faster reads of the joint frames
and the hand-written cross product change no rounding; the combined call shares only the
forward kinematics of the configuration the stop starts at."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lvibra.collision.surface import (
    surface_path_length,
    surface_speed,
    surface_speed_and_path_length,
)
from lvibra.collision.world import CollisionWorld
from tests.conftest import robot_for


def _frames(world, joints):
    data = world.robot.data
    return np.array([data.oMi[j].rotation for j in joints]), np.array([data.oMi[j].translation for j in joints])


def _ends(world, rotations, origins):
    row = world.moving_rows
    return np.matmul(world.moving_axes, rotations[row].transpose(0, 2, 1)) + origins[row][:, None, :]


def reference_speed(world, q, qd):
    model, data = world.robot.model, world.robot.data
    pin.computeJointJacobians(model, data, q)
    joints, row = world.moving_joints, world.moving_rows
    twists = np.array([pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) @ qd for j in joints])
    rotations, origins = _frames(world, joints)
    ends = _ends(world, rotations, origins)
    v, w = twists[row, :3], twists[row, 3:]
    speeds = np.linalg.norm(v[:, None, :] + np.cross(w[:, None, :], ends - origins[row][:, None, :]), axis=2).max(axis=1)
    return float(np.max(speeds + np.linalg.norm(w, axis=1) * world.moving_radii))


def reference_path_length(world, configurations):
    model, data = world.robot.model, world.robot.data
    joints, row = world.moving_joints, world.moving_rows
    travelled = np.zeros(len(world.moving))
    previous = None
    for q in configurations:
        pin.forwardKinematics(model, data, q)
        rotations, origins = _frames(world, joints)
        ends = _ends(world, rotations, origins)
        if previous is not None:
            r0, e0 = previous
            trace = np.sum(rotations * r0, axis=(1, 2))
            cos = np.clip((trace - 1.0) / 2.0, -1.0, 1.0)
            travelled += np.linalg.norm(ends - e0, axis=2).max(axis=1) + np.arccos(cos)[row] * world.moving_radii
        previous = (rotations, ends)
    return float(travelled.max(initial=0.0))


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_the_surface_figures_are_the_reference_bit_for_bit(cell):
    robot = robot_for(cell, 2, 2)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(11)
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for _ in range(300):
        q = rng.uniform(lower, upper)
        d = rng.uniform(-0.3, 0.3, size=q.shape)
        qd = rng.uniform(-1.0, 1.0) * d
        path = [q + s * d for s in np.linspace(0.0, rng.uniform(0.0, 0.2), 3)]
        path[0] = q.copy()
        speed, length = surface_speed_and_path_length(world, q, qd, path)
        assert speed == reference_speed(world, q, qd) == surface_speed(world, q, qd)
        assert length == reference_path_length(world, path) == surface_path_length(world, path)
        other = [q + 1e-3 * d, *path[1:]]  # not starting at q: nothing shared
        assert surface_speed_and_path_length(world, q, qd, other)[1] == reference_path_length(world, other)
