"""IK: forward kinematics of every solution lands on its pose; failures say why."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lvibra.cell.spec import load_cell
from lvibra.collision.world import CollisionWorld
from lvibra.errors import UnreachablePoseError
from lvibra.kinematics.ik import solve_ik
from lvibra.kinematics.robot import Robot, tool_down_rotation
from lvibra.motion.planner import MotionPlanner
from tests.conftest import robot_for


def expected_pose(spec, name: str) -> pin.SE3:
    """A location's pose recomputed from the cell file alone (not from lvibra's Grid)."""
    rotation = pin.rpy.rpyToMatrix(np.pi, 0.0, spec.motion.tool_yaw)
    if name == "pack":
        return pin.SE3(rotation, np.array(spec.pack.position))
    index = int(name[1:])
    r, c = divmod(index, spec.grid.cols)
    g = spec.grid
    xyz = np.array([
        g.center[0] + (r - (g.rows - 1) / 2) * g.pitch,
        g.center[1] + (c - (g.cols - 1) / 2) * g.pitch,
        spec.table.height + spec.motion.approach_height,
    ])
    return pin.SE3(rotation, xyz)


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
@pytest.mark.parametrize("size", [2, 3])
def test_every_location_fk_within_1mm_and_0_01rad(cell, size):
    robot = robot_for(cell, size, size)
    planner = MotionPlanner(robot, CollisionWorld(robot))
    names, _xyz, qs = planner.solve_locations()
    assert names == ["home", *[f"c{i}" for i in range(size * size)], "pack"]
    # An independent model of the same URDF computes the forward kinematics.
    check = Robot(load_cell(cell, size, size))
    for name, q in zip(names[1:], qs[1:], strict=True):
        target = expected_pose(robot.spec, name)
        pose = check.tool_pose(q)
        assert np.linalg.norm(pose.translation - target.translation) <= 1e-3, name
        assert np.linalg.norm(pin.log3(target.rotation.T @ pose.rotation)) <= 0.01, name
        assert np.all(q >= robot.limits.lower) and np.all(q <= robot.limits.upper), name
    assert np.array_equal(qs[0], robot.home)


def test_ik_recovers_random_reachable_poses():
    robot = robot_for("panda", 2, 2)
    rng = np.random.default_rng(7)
    lo, hi = robot.limits.lower, robot.limits.upper
    for _ in range(40):
        q_true = lo + (hi - lo) * rng.uniform(0.1, 0.9, size=robot.dof)
        target = robot.tool_pose(q_true)
        seed = np.clip(q_true + rng.normal(0, 0.2, robot.dof), lo, hi)
        result = solve_ik(robot, target, [seed])
        pose = robot.tool_pose(result.q)
        assert np.linalg.norm(pose.translation - target.translation) <= 1e-4
        assert np.linalg.norm(pin.log3(target.rotation.T @ pose.rotation)) <= 1e-3


def test_ik_is_deterministic_and_tries_seeds_in_order():
    robot = robot_for("panda", 2, 2)
    target = pin.SE3(tool_down_rotation(0.0), np.array([0.5, 0.1, 0.2]))
    a = solve_ik(robot, target, [robot.home])
    b = solve_ik(robot, target, [robot.home, np.zeros(7)])
    assert np.array_equal(a.q, b.q) and b.seed_index == 0


def test_unreachable_target_reports_residual_and_iterations():
    robot = robot_for("ur5", 2, 2)
    target = pin.SE3(tool_down_rotation(0.0), np.array([2.0, 0.0, 0.3]))
    with pytest.raises(UnreachablePoseError, match=r"location 'far' at \[2\.000, 0\.000, 0\.300\] m is unreachable: best residual 1\d{3}\.\d mm and [\d.]+ rad after 600 iterations from 2 seeds") as info:
        solve_ik(robot, target, [robot.home, robot.home * 0.5], location="far")
    assert info.value.iterations == 600
    assert info.value.position_error_m > 1.0
