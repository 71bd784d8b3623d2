"""S_s of a per-joint Ruckig stop."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.motion.stopping import stopping_distance
from lvibra.motion.ruckig_adapter import RuckigLimits
from tests.conftest import robot_for


def test_stopping_distance_is_zero_at_rest_and_grows_with_speed():
    robot = robot_for("panda", 2, 2)
    limits = RuckigLimits(robot.limits.velocity, robot.limits.acceleration, robot.limits.jerk)
    q = robot.home
    assert stopping_distance(robot, q, np.zeros(7), np.zeros(7), limits, 0.001) == 0.0
    direction = np.array([1.0, 0.5, 0.0, 0.3, 0.0, 0.2, 0.0])
    slow = stopping_distance(robot, q, 0.2 * direction, np.zeros(7), limits, 0.001)
    fast = stopping_distance(robot, q, 1.0 * direction, np.zeros(7), limits, 0.001)
    assert 0 < slow < fast
    # Joint 1 alone: the tool circles the base axis at radius rho, and a jerk-limited stop from
    # v with zero acceleration turns v^2 / (2 a) + v a / (2 j) (when v > a^2 / j).
    v, a, j = 1.0, robot.limits.acceleration[0], robot.limits.jerk[0]
    qd = np.zeros(7)
    qd[0] = v
    rho = np.linalg.norm(robot.tool_pose(q).translation[:2])
    expected = rho * (v**2 / (2 * a) + v * a / (2 * j))
    assert stopping_distance(robot, q, qd, np.zeros(7), limits, 0.001) == pytest.approx(expected, rel=0.01)
