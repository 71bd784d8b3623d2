"""The cleaning and the assembly agents: each wants the manipulator whenever it has work.

The cleaning agent has work where a clean changes the table (T or PT), the assembly agent
where an assemble packs a piece (P): what each action does to a cell is stated once, in
:mod:`lvibra.cell.table`. Holding the arm, a worker decides where to act (its nearest such
cell, or the control agent's goal); whoever runs the arm turns that :class:`Work` into motion.
Afterwards it tells everyone the table as the arm left it and gives the arm back. Who gets the
arm is decided only by the resource protocol and the authority structure.
"""

from __future__ import annotations

from dataclasses import dataclass

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import PACKED, Content, TableState, after_clean
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import MANIPULATOR
from lvibra.society.cell import CellState
from lvibra.society.messages import Kind, Message

WORKERS = {"cleaning": ActionKind.CLEAN, "assembly": ActionKind.ASSEMBLE}
"""Each worker's name and the action it does."""


def has_work(action: ActionKind, content: Content) -> bool:
    """True where ``action`` changes the cell: a clean wipes trash, an assemble packs a piece."""
    if action is ActionKind.ASSEMBLE:
        return bool(PACKED[content])
    return after_clean(content) != content


@dataclass(frozen=True)
class Work:
    """A worker's decision: do ``action`` at ``cell``, moving the arm there first if it is
    elsewhere."""

    agent: str
    action: ActionKind
    """ASSEMBLE or CLEAN."""
    cell: int


class WorkerAgent(AutonomousAgent):
    """Cleaning or assembly: requests the arm while it has work, acts on the nearest cell."""

    def __init__(self, name: str, cell: CellState, on_goals_only: bool = False,
                 manipulator: str = MANIPULATOR, action: ActionKind | None = None) -> None:
        super().__init__(name, primitives={"seconds_to": cell.seconds_to})
        self.cell = cell
        self.action = WORKERS[name] if action is None else action
        """The action this agent does (by default, the one its name says)."""
        self.manipulator = manipulator
        """The arm it works with (one of several arms: ``manipulator.<arm>``)."""
        self.on_goals_only = on_goals_only
        """Under dynamic authority a worker acts only on the control agent's goals."""
        self.goal: int | None = None

    def _wants(self, content: Content) -> bool:
        return has_work(self.action, content)

    def work(self) -> list[int]:
        """Cells to act on: the goal, or those the world model shows with this agent's work."""
        if self.goal is not None:
            return [self.goal]
        table = self.world.facts.get("table")
        if table is None or self.on_goals_only:
            return []
        return [i for i, c in enumerate(table.cells) if self._wants(c)]

    def still_wanted(self, cell: int) -> bool:
        """True while the world model still shows this agent's work at ``cell`` (a clean at a
        piece with trash on it, an assemble at a clean piece)."""
        table = self.world.facts.get("table")
        return table is not None and self._wants(table.cells[cell])

    def keeps(self, work: Work, seen: TableState | None) -> bool:
        """After moving to ``work``'s cell: go on acting there? Yes while it holds the arm,
        unless the world model has changed since it showed ``seen`` and no longer shows the work
        there (the camera saw a person change the cell during the move: decide again)."""
        if self.manipulator not in self.held:  # preempted during the move: the preemptor acts
            return False
        return self.world.facts.get("table") == seen or self.still_wanted(work.cell)

    def on_message(self, message: Message) -> None:
        """Track grants (the base), and take a GOAL from the control agent."""
        super().on_message(message)
        if message.kind is Kind.GOAL:
            self.goal = int(message.content["cell"])

    def want_arm(self) -> None:
        """Ask for the manipulator when there is work and it is not held already."""
        if self.work() and self.manipulator not in self.held:
            self.request(self.manipulator)

    def target(self) -> int | None:
        """The cell it would act on now: the nearest work cell (where the arm is costs nothing;
        ties go to the lower index), or None when there is no work."""
        todo = self.work()
        if not todo:
            return None
        seconds_to = self.primitives["seconds_to"]
        return min(todo, key=lambda i: (seconds_to(i), i))

    def decide(self) -> Work | None:
        """Holding the arm: act on :meth:`target` (the goal is used up), or None when there is
        no work."""
        target = self.target()
        self.goal = None
        return None if target is None else Work(self.name, self.action, target)

    def report(self) -> None:
        """After its work: tell everyone the table as the arm left it, give the arm back."""
        table = self.cell.table
        self.world.update({"table": table})
        self.communicator.send(Kind.INFORM, "*", table=table)
        self.release(self.manipulator)
