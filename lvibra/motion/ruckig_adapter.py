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
    """One Ruckig trajectory, evaluated at any time in [0, duration].

    With ``line = (q0, d)`` the Ruckig trajectory is the 1-DoF path parameter s(t) in [0, 1]
    and the joint state is ``q0 + s d`` (with ``s' d`` and ``s'' d``); otherwise it is the
    joint trajectory itself.
    """

    def __init__(
        self,
        trajectory: ruckig.Trajectory,
        duration: float,
        line: tuple[np.ndarray, np.ndarray] | None = None,
        path_limits: RuckigLimits | None = None,
        offset: float = 0.0,
    ) -> None:
        self._trajectory = trajectory
        self._line = line
        self._offset = offset
        self.path_limits = path_limits
        """The limits of the path parameter s of a line segment (None for a joint one)."""
        self.duration = duration
        """Length [s], a whole number of sampling periods."""

    @property
    def line(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(q0, d) of a line segment: the joint state is ``q0 + s d``; None for a joint one."""
        return self._line

    def tail(self, t0: float) -> Segment:
        """The rest of this segment from its time ``t0`` [s], as a segment of its own (time 0
        of the tail is time ``t0`` of this one; nothing is planned again)."""
        return Segment(self._trajectory, self.duration - t0, self._line, self.path_limits, self._offset + t0)

    def _state(self, t: float) -> tuple[list[float], list[float], list[float]]:
        return self._trajectory.at_time(min(max(self._offset + t, 0.0), self._trajectory.duration))

    def path_state(self, t: float) -> tuple[float, float, float]:
        """s, s' and s'' of a line segment at time ``t`` [s]."""
        if self._line is None:
            raise MotionError("path_state: this segment is not a straight joint line")
        p, v, a = self._state(t)
        return float(p[0]), float(v[0]), float(a[0])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s^2] at time ``t`` [s]."""
        p, v, a = self._state(t)
        if self._line is None:
            return np.asarray(p), np.asarray(v), np.asarray(a)
        q0, d = self._line
        return q0 + p[0] * d, v[0] * d, a[0] * d

    def sample(self, period: float, steps: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K+1, n) samples at t = 0, period, ..., K period, where K is ``steps`` (default:
        the whole duration)."""
        count = round(self.duration / period) if steps is None else steps
        end = self._trajectory.duration
        states = np.array(
            [np.concatenate(self._trajectory.at_time(min(self._offset + k * period, end))) for k in range(count + 1)]
        )
        if self._line is None:
            n = self._trajectory.degrees_of_freedom
            return states[:, :n].copy(), states[:, n : 2 * n].copy(), states[:, 2 * n :].copy()
        q0, d = self._line
        return q0 + np.outer(states[:, 0], d), np.outer(states[:, 1], d), np.outer(states[:, 2], d)


def _calculate(inp: ruckig.InputParameter, period: float, what: str) -> Segment:
    dof = inp.degrees_of_freedom
    otg = ruckig.Ruckig(dof, period)
    trajectory = ruckig.Trajectory(dof)
    try:
        result = otg.calculate(inp, trajectory)
    except ruckig.RuckigError as exc:
        # Ruckig's text is the reason on its first line, then a dump of the whole input.
        lines = str(exc).strip().splitlines() or ["(no reason given)"]
        reason = lines[0].strip().removeprefix("[ruckig] ").removesuffix("input:").strip()
        raise MotionError(f"{what}: Ruckig rejected the input: {reason}") from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise MotionError(f"{what}: Ruckig found no trajectory ({result.name})")
    # Discrete durations are whole periods already; a brake (no synchronisation) is padded to
    # the next whole period, holding still at its end.
    steps = math.ceil(trajectory.duration / period - 1e-6)
    return Segment(trajectory, steps * period)


def _check_limits(limits: RuckigLimits, what: str) -> None:
    for name, values, unit in (
        ("velocity", limits.velocity, "rad/s"),
        ("acceleration", limits.acceleration, "rad/s^2"),
        ("jerk", limits.jerk, "rad/s^3"),
    ):
        bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
        if bad.size:
            j = int(bad[0])
            raise MotionError(f"{what}: {name} limit of joint {j} is {values[j]} {unit}; it must be > 0 and finite")


def _input(q0: np.ndarray, limits: RuckigLimits) -> ruckig.InputParameter:
    inp = ruckig.InputParameter(len(q0))
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    # Durations become whole sampling periods, so segments join on the sample grid.
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    return inp


TINY_MOVE = 1e-2
"""Largest joint span [rad] of a move that :func:`plan_segment` may time under the path limits
of a move this long, where Ruckig fails on its own (far smaller) span's."""


def plan_segment(
    q0: np.ndarray, q1: np.ndarray, limits: RuckigLimits, period: float, what: str = "segment"
) -> Segment:
    """Time-optimal rest-to-rest trajectory along the straight joint line ``q0`` -> ``q1``.

    Ruckig times the path parameter s from 0 to 1 under the tightest of the joints' limits
    divided by their share of the move (|s'| |d_i| <= v_i, and so on for acceleration and
    jerk), so every joint stays inside its own limits and the path is exactly the line. This
    is what Ruckig's phase synchronisation gives where it is feasible; where it is not, Ruckig
    falls back to time synchronisation and leaves the line, and the swept collision check of
    the line would no longer be a check of the trajectory.
    """
    _check_limits(limits, what)
    q0 = np.asarray(q0, dtype=float)
    d = np.asarray(q1, dtype=float) - q0
    span = np.abs(d)
    moving = span > 0
    if not moving.any():
        raise MotionError(f"{what}: start and end are the same configuration")
    if not np.all(np.isfinite(np.concatenate([q0, d]))):
        raise MotionError(f"{what}: configurations must be finite, got {q0} -> {q0 + d} rad")

    def timed(spans: np.ndarray) -> Segment:
        """s from 0 to 1 at rest under the joints' limits divided by ``spans``."""
        path_limits = RuckigLimits(*(np.array([np.min(lim[moving] / spans[moving])]) for lim in
                                     (limits.velocity, limits.acceleration, limits.jerk)))
        inp = _input(np.zeros(1), path_limits)
        inp.current_position = [0.0]
        inp.target_position = [1.0]
        segment = _calculate(inp, period, what)
        return Segment(segment._trajectory, segment.duration, (q0, d), path_limits)

    try:
        return timed(span)
    except MotionError:
        if span.max() >= TINY_MOVE:
            raise
        # A move of a fraction of a milliradian (the rest of a step braked just short of its
        # end) gives path limits of 1e4 and more, on which Ruckig's synchronisation fails: time
        # it under the path limits of a TINY_MOVE move instead, slower, on the same line, and
        # inside every joint's limits.
        return timed(np.full_like(span, TINY_MOVE))


def plan_path_brake(segment: Segment, t: float, period: float) -> Segment:
    """The fastest jerk-limited stop of a line segment from its state at time ``t`` [s],
    staying on its line: Ruckig's velocity interface brings s' and s'' to zero under the
    segment's path limits, so every joint keeps within its own limits and the arm stops on
    the path that was checked for collisions. The returned segment's s is absolute (it starts
    at the s of time ``t``)."""
    if segment.line is None or segment.path_limits is None:
        raise MotionError("brake: only a straight joint-line segment can be braked on its path")
    s, sd, sdd = segment.path_state(t)
    limits = segment.path_limits
    inp = _input(np.zeros(1), limits)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position = [s]
    inp.current_velocity = [sd]
    inp.current_acceleration = [sdd]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    inp.duration_discretization = ruckig.DurationDiscretization.Continuous
    try:
        brake = _calculate(inp, period, "brake")
    except MotionError as exc:
        raise MotionError(f"{exc} (path state s = {s!r}, s' = {sd!r}, s'' = {sdd!r})") from None
    return Segment(brake._trajectory, brake.duration, segment.line, limits)


def plan_path_retime(segment: Segment, t: float, period: float, override: float) -> Segment:
    """The rest of a line segment from its state at time ``t`` [s], retimed with the speed
    override ``override`` in (0, 1]: Ruckig's position interface takes s to 1 at rest under the
    segment's path limits with the velocity limit scaled by ``override`` (acceleration and
    jerk keep theirs, so the arm slows as fast as it may brake). From a state faster than the
    new limit Ruckig first brakes into it. The path stays the checked line: s never leaves
    [0, 1]. The returned segment's s is absolute and it keeps the nominal path limits, so a
    brake or a later retime starts from the full limits. MotionError where Ruckig finds no
    such trajectory or its s would leave the line."""
    if segment.line is None or segment.path_limits is None:
        raise MotionError("retime: only a straight joint-line segment can be retimed on its path")
    if not 0.0 < override <= 1.0:
        raise MotionError(f"retime: the speed override is {override!r}; it must be in (0, 1]")
    s, sd, sdd = segment.path_state(t)
    limits = segment.path_limits
    inp = _input(np.zeros(1), RuckigLimits(limits.velocity * override, limits.acceleration, limits.jerk))
    inp.current_position, inp.current_velocity, inp.current_acceleration = [s], [sd], [sdd]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.duration_discretization = ruckig.DurationDiscretization.Continuous
    try:
        retimed = _calculate(inp, period, "retime")
    except MotionError as exc:
        raise MotionError(f"{exc} (path state s = {s!r}, s' = {sd!r}, s'' = {sdd!r})") from None
    extrema = retimed._trajectory.position_extrema[0]
    if extrema.max > 1.0 + 1e-9 or extrema.min < -1e-9:
        raise MotionError(f"retime: the path would leave the line (s from {extrema.min:.6f} to {extrema.max:.6f})")
    return Segment(retimed._trajectory, retimed.duration, segment.line, limits)


def plan_brake(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: RuckigLimits, period: float
) -> Segment:
    """Fastest jerk-limited stop from state (``q``, ``qd``, ``qdd``) to zero velocity and
    acceleration, within the velocity, acceleration and jerk limits."""
    _check_limits(limits, "brake")
    inp = _input(np.asarray(q, dtype=float), limits)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position = np.asarray(q, dtype=float).tolist()
    inp.current_velocity = np.asarray(qd, dtype=float).tolist()
    inp.current_acceleration = np.asarray(qdd, dtype=float).tolist()
    inp.target_velocity = [0.0] * len(q)
    inp.target_acceleration = [0.0] * len(q)
    inp.synchronization = ruckig.Synchronization.No
    # Discrete durations are for segments that join on the sample grid; a brake is padded to
    # it instead (Ruckig's discrete step search can fail on unsynchronised stops).
    inp.duration_discretization = ruckig.DurationDiscretization.Continuous
    return _calculate(inp, period, "brake")
