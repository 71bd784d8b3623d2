"""S_s of a per-joint Ruckig stop."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_path_brake
from lvibra.motion.stopping import stopping_distance
from tests.conftest import model_for, robot_for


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


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_the_cell_files_stopping_time_bounds_every_brake_on_a_path(cell):
    """T_s of the cell file is at least the longest brake the arm can make on any of its lines.

    A state on a limit-respecting path has s' + s''^2 / (2 j) <= v (it must ramp its
    acceleration down before it reaches the velocity limit), so a brake takes at most a / j
    (ramp the acceleration to zero) plus v / a + a / j (a stop from the velocity limit): v / a
    + 2 a / j in the line's path limits. Ruckig's brakes from states along every motion step of
    the model stay within that bound, and the bound within T_s."""
    model = model_for(cell, 2, 2)
    stopping_time = load_cell(cell).safety.stopping_time
    worst_bound = worst_brake = 0.0
    for primitive in model.primitives():
        for step in primitive.steps:
            segment = model.segment(step)
            if segment is None:
                continue
            limits = segment.path_limits
            v, a, j = limits.velocity[0], limits.acceleration[0], limits.jerk[0]
            bound = v / a + 2 * a / j
            worst_bound = max(worst_bound, bound)
            for t in np.linspace(0.0, segment.duration, 12)[1:-1]:
                brake = plan_path_brake(segment, float(t), model.period)
                assert brake.duration <= bound + 2 * model.period, (step.label, t)
                worst_brake = max(worst_brake, brake.duration)
    assert worst_brake <= worst_bound <= stopping_time + 1e-9
    assert worst_brake > 0.8 * worst_bound  # and it is not loose: some brake comes close to it
