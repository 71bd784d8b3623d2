"""S_s of a per-joint stop: how far the joint frames travel while Ruckig brakes every joint."""

from __future__ import annotations

import numpy as np

from lvibra.collision.surface import path_length
from lvibra.kinematics.robot import Robot
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_brake


def stopping_distance(
    robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: RuckigLimits, period: float
) -> float:
    """S_s: the longest path [m] a joint frame or the tool travels while the arm brakes from
    (q, qd, qdd) to standstill with Ruckig's fastest jerk-limited stop."""
    if not np.any(qd) and not np.any(qdd):
        return 0.0
    brake = plan_brake(q, qd, qdd, limits, period)
    qs, _, _ = brake.sample(period)
    return path_length(robot, qs)
