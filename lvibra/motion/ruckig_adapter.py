"""The one seam to Ruckig: time-optimal jerk-limited segments and brake trajectories.

Ruckig's Python binding fails in two ways: it raises ``RuckigError`` for invalid input, and it
returns a negative ``Result`` code when it finds no trajectory. Both become
:class:`~lvibra.errors.MotionError` here; nothing else in lvibra imports ruckig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig

from lvibra.errors import MotionError
from lvibra.kinematics.robot import JointLimits


@dataclass(frozen=True)
class RuckigLimits:
    """Kinematic limits handed to Ruckig, each an (n,) array."""

    velocity: np.ndarray
    """[rad/s]"""
    acceleration: np.ndarray
    """[rad/s^2]"""
    jerk: np.ndarray
    """[rad/s^3]"""

    @classmethod
    def from_joint_limits(cls, limits: JointLimits) -> RuckigLimits:
        """The velocity, acceleration and jerk rows of a robot's limits."""
        return cls(limits.velocity, limits.acceleration, limits.jerk)


class Segment:
    """One Ruckig trajectory, evaluated at any time in [0, duration]."""

    def __init__(self, trajectory: ruckig.Trajectory, duration: float) -> None:
        self._trajectory = trajectory
        self.duration = duration
        """Length [s], a whole number of sampling periods."""

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s^2] at time ``t`` [s]."""
        q, qd, qdd = self._trajectory.at_time(min(max(t, 0.0), self.duration))
        return np.asarray(q), np.asarray(qd), np.asarray(qdd)

    def sample(self, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K+1, n) samples at t = 0, period, ..., duration."""
        steps = round(self.duration / period)
        n = self._trajectory.degrees_of_freedom
        q = np.empty((steps + 1, n))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        at_time = self._trajectory.at_time
        for k in range(steps + 1):
            q[k], qd[k], qdd[k] = at_time(k * period)
        return q, qd, qdd


def _calculate(inp: ruckig.InputParameter, period: float, what: str) -> Segment:
    dof = inp.degrees_of_freedom
    otg = ruckig.Ruckig(dof, period)
    trajectory = ruckig.Trajectory(dof)
    try:
        result = otg.calculate(inp, trajectory)
    except ruckig.RuckigError as exc:
        raise MotionError(f"{what}: Ruckig rejected the input: {str(exc).strip()}") from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise MotionError(f"{what}: Ruckig found no trajectory ({result.name})")
    duration = trajectory.duration
    steps = round(duration / period)
    if not math.isclose(steps * period, duration, rel_tol=0, abs_tol=1e-9):
        raise MotionError(f"{what}: duration {duration} s is not a multiple of {period} s")
    return Segment(trajectory, steps * period)


def _input(q0: np.ndarray, limits: RuckigLimits) -> ruckig.InputParameter:
    inp = ruckig.InputParameter(len(q0))
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    # Durations become whole sampling periods, so segments join on the sample grid.
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    return inp


def plan_segment(
    q0: np.ndarray, q1: np.ndarray, limits: RuckigLimits, period: float, what: str = "segment"
) -> Segment:
    """Time-optimal rest-to-rest trajectory from ``q0`` to ``q1`` [rad].

    Phase synchronisation makes every joint follow the same normalised profile, so the path is
    the straight joint-space line from ``q0`` to ``q1``: checking that line for collisions
    checks the trajectory, in either direction.
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    inp = _input(q0, limits)
    inp.current_position = q0.tolist()
    inp.current_velocity = [0.0] * len(q0)
    inp.current_acceleration = [0.0] * len(q0)
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * len(q0)
    inp.target_acceleration = [0.0] * len(q0)
    inp.synchronization = ruckig.Synchronization.Phase
    return _calculate(inp, period, what)


def plan_brake(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: RuckigLimits, period: float
) -> Segment:
    """Fastest jerk-limited stop from state (``q``, ``qd``, ``qdd``) to zero velocity and
    acceleration, within the velocity, acceleration and jerk limits."""
    inp = _input(np.asarray(q, dtype=float), limits)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position = np.asarray(q, dtype=float).tolist()
    inp.current_velocity = np.asarray(qd, dtype=float).tolist()
    inp.current_acceleration = np.asarray(qdd, dtype=float).tolist()
    inp.target_velocity = [0.0] * len(q)
    inp.target_acceleration = [0.0] * len(q)
    inp.synchronization = ruckig.Synchronization.No
    return _calculate(inp, period, "brake")
