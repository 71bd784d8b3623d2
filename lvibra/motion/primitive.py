"""Primitives: one action's motion as a labelled sequence of rest-to-rest steps."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from lvibra.cell.layout import ActionKind
from lvibra.motion.ruckig_adapter import Segment


class StepKind(StrEnum):
    """What a step of a primitive does. The string is its label in trajectory files."""

    MOVE = "move"
    """The straight joint move of a moveTo (or its connecting move)."""
    LIFT = "lift"
    TRANSFER = "transfer"
    """Between the two via poses above a move's ends."""
    DESCEND = "descend"
    GRASP = "grasp"
    """The gripper closes (a dwell): an assemble takes its piece, or finds none."""
    PLACE = "place"
    RELEASE = "release"
    """The gripper opens over the pack bin (a dwell): the piece is packed."""
    WIPE = "wipe"
    RISE = "rise"
    CARRY = "carry"
    """An assemble's move from the cell to the pack station."""
    CARRY_LIFT = "carry lift"
    CARRY_TRANSFER = "carry transfer"
    CARRY_DESCEND = "carry descend"

    @property
    def reversed(self) -> StepKind:
        """The kind of this step run backwards (a lift becomes a descent)."""
        return {StepKind.LIFT: StepKind.DESCEND, StepKind.DESCEND: StepKind.LIFT}.get(self, self)

    @property
    def carried(self) -> StepKind:
        """The kind of this move step when it carries a piece to the pack station."""
        return {StepKind.MOVE: StepKind.CARRY, StepKind.LIFT: StepKind.CARRY_LIFT,
                StepKind.TRANSFER: StepKind.CARRY_TRANSFER, StepKind.DESCEND: StepKind.CARRY_DESCEND}[self]


@dataclass(frozen=True)
class Step:
    """One rest-to-rest piece of a primitive: a joint move, or a dwell when ``q0 == q1``."""

    label: StepKind
    """What the step does (a StepKind, or its string)."""
    q0: np.ndarray = field(repr=False)
    """Start configuration [rad]."""
    q1: np.ndarray = field(repr=False)
    """End configuration [rad]."""
    duration: float
    """Length [s]: Ruckig's time-optimal duration, or the dwell time."""
    dwell: bool = False
    """True for a hold in place (grasp, release)."""
    segment: Segment | None = field(default=None, compare=False, repr=False)
    """The Ruckig segment that timed it, when it was planned in this process (a step read
    from the cache has none until :meth:`MotionModel.segment` plans it)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "label", StepKind(self.label))

    def __getstate__(self) -> dict[str, object]:
        # A Ruckig trajectory cannot be pickled or copied: a copy plans its segment again.
        state = dict(self.__dict__)
        state["segment"] = None
        return state

    @property
    def holds(self) -> bool:
        """True when the arm stands still for the step (a dwell, or a zero-length move)."""
        return self.dwell or np.array_equal(self.q0, self.q1)

    def reversed(self) -> Step:
        """The same step run backwards."""
        return Step(self.label.reversed, self.q1, self.q0, self.duration, self.dwell)


@dataclass(frozen=True)
class Primitive:
    """One action's motion: ``moveTo``, ``assemble``, its failed attempt, or ``clean``."""

    action: ActionKind
    """move, assemble, assemble_fail, clean (or connect, in an exported tour)."""
    start: str
    """Location it starts from."""
    end: str
    """Location it ends at."""
    cell: str
    """The cell it acts on (the target cell of a move)."""
    steps: tuple[Step, ...]

    @property
    def label(self) -> str:
        """``"move home->c0"``, ``"assemble c0"``, ..."""
        if self.action in (ActionKind.MOVE, ActionKind.CONNECT):
            return f"move {self.start}->{self.end}"
        return f"{self.action} {self.cell}"

    @property
    def duration(self) -> float:
        """Total time [s] (whole sampling periods; rounded to 1 ns against summation noise)."""
        return round(float(sum(s.duration for s in self.steps)), 9)

    @property
    def q_start(self) -> np.ndarray:
        """First configuration [rad]."""
        return self.steps[0].q0

    @property
    def q_end(self) -> np.ndarray:
        """Last configuration [rad]."""
        return self.steps[-1].q1

    def reversed(self) -> Primitive:
        """This primitive run backwards (its steps reversed, start and end swapped)."""
        steps = tuple(s.reversed() for s in reversed(self.steps))
        return Primitive(self.action, self.end, self.start, self.start, steps)

    def relabelled(self, action: ActionKind) -> Primitive:
        """The same motion under another action kind (a tour's connecting moves)."""
        return Primitive(action, self.start, self.end, self.cell, self.steps)
