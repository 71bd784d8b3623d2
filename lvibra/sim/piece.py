"""What the arm executes: a worker's :class:`Job` (one action's steps, from the arm's state)
and the :class:`Piece` stretches it is executed as (a segment of a step, a dwell, a brake or a
hold), from which the result samples the executed trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvibra.cell.layout import ActionKind, cell_name
from lvibra.errors import MotionError
from lvibra.motion.primitive import Primitive, Step
from lvibra.motion.ruckig_adapter import Segment, plan_path_brake
from lvibra.motion.trajectory import TrajectoryBuilder

BRAKE = "brake"
"""The action of a piece in which the arm brakes."""
HOLD = "hold"
"""The action of a piece in which the stopped arm waits for the person to go."""
OFF_PATH = "off-path"
"""The name of where the arm stopped when its worker gave up a move (the start of the next
move's label: ``move off-path->c4``)."""


@dataclass
class Piece:
    """A stretch of the executed arm motion: a segment of a step, a dwell, a brake or a hold."""

    k0: int
    """Start, in motion periods."""
    n: int
    """Length, in motion periods."""
    agent: str
    action: str
    """The job's action, or :data:`BRAKE` / :data:`HOLD`."""
    label: str
    start: str
    end: str
    segment: Segment | None
    q: np.ndarray
    """The configuration held when ``segment`` is None [rad]."""
    override: float = 1.0
    """The speed override the segment was retimed with (1: the nominal motion)."""
    _stops: dict[int, Segment | None] = field(default_factory=dict, init=False, repr=False, compare=False)
    looks: dict[int, object] = field(default_factory=dict, init=False, repr=False, compare=False)
    """What the collision agent's monitor measured of this stretch, per time step."""

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at local time ``t`` [s]."""
        if self.segment is None:
            zero = np.zeros_like(self.q)
            return self.q, zero, zero
        return self.segment.at(t)

    def add_to(self, builder: TrajectoryBuilder, period: float) -> None:
        """Append this stretch, sampled every ``period`` [s], to an executed trajectory (spans
        that continue one another merge)."""
        where = (self.label, self.action, self.start, self.end)
        if self.segment is None:
            builder.hold(self.q, self.n, *where, merge=True)
        else:
            builder.add(*self.segment.sample(period, self.n), *where, merge=True)

    def line(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, d) of the joint line the segment runs on: its state is ``q0 + s d``."""
        line = None if self.segment is None else self.segment.line
        if line is None:
            raise MotionError(f"{self.label}: the arm only runs on straight joint lines")
        return line

    def stop(self, t: float, period: float) -> Segment | None:
        """The stop of the arm from local time ``t`` [s] (None where it is at rest), planned once
        per time step: the collision agent's S_p and the brake the arm makes are the same stop.

        It is Ruckig's fastest stop on the path, or the rest of the planned segment where that
        one is the shorter stop (it ends at rest at the end of the line; near there Ruckig's stop
        would overshoot the line's end, or finds no profile when the planned deceleration is
        already at its limits)."""
        k = round(t / period)
        if k not in self._stops:
            self._stops[k] = self._plan_stop(t, period)
        return self._stops[k]

    def _plan_stop(self, t: float, period: float) -> Segment | None:
        if self.segment is None:
            return None
        if self.segment.line is not None:  # q' = s' d and q'' = s'' d with d != 0
            _, sd, sdd = self.segment.path_state(t)
            if sd == 0.0 and sdd == 0.0:
                return None
        else:
            _, qd, qdd = self.segment.at(t)
            if not np.any(qd) and not np.any(qdd):
                return None
        try:
            brake = plan_path_brake(self.segment, t, period)
        except MotionError:
            return self.segment.tail(t)
        if brake.path_state(brake.duration)[0] > 1.0:
            return self.segment.tail(t)
        return brake


@dataclass
class Job:
    """One action of a worker as the arm executes it: its steps, from the arm's state."""

    agent: str
    action: ActionKind
    """MOVE, ASSEMBLE or CLEAN."""
    cell: int
    steps: list[Step]
    start: str
    end: str
    """Location names it starts and ends at."""
    end_location: int
    failed: bool = False
    """True once an assemble found no piece (the rest of its steps are dropped)."""
    diverted: bool = False
    """True once its worker gave the move up on the way (the arm stopped off the path)."""

    @classmethod
    def of(cls, agent: str, primitive: Primitive, cell: int, end_location: int) -> Job:
        """The job that runs ``primitive`` at ``cell`` for ``agent``, ending at ``end_location``."""
        return cls(agent, primitive.action, cell, list(primitive.steps), primitive.start, primitive.end, end_location)

    @property
    def label(self) -> str:
        """``"move home->c0"``, ``"assemble c0"``, ..."""
        if self.action is ActionKind.MOVE:
            return f"move {self.start}->{self.end}"
        return f"{self.action} {cell_name(self.cell)}"
