"""The agents of the assembly cell.

* The camera agent reads the table into everyone's world model (INFORM "table").
* The cleaning and the assembly agents each want the manipulator whenever they have work: the
  cleaning agent while a cell holds trash (T or PT), the assembly agent while a cell holds a
  clean piece. Holding it, an agent plans its jobs (move to its nearest such cell, act there),
  the arm executes them, and the agent informs the new table and releases. Who gets the arm is
  decided only by the resource protocol and the authority structure.
* The collision-avoidance agent watches the separation between the arm and any person and
  takes the manipulator (rule 2: it outranks everyone) when it drops to the protective
  separation distance; it gives it back when the person has gone.
* ``fixed`` authority (VIBRA): cleaning outranks assembly, so trash is cleaned wherever it is
  before assembly proceeds.
* ``dynamic`` authority (L-VIBRA): the control agent asks its policy (state -> action, the
  MDP's action indices) what to do next, and before each action raises the agent that does it
  above the other one on the manipulator, then sends it the GOAL. Trash that blocks nothing is
  left alone when the policy says so.

The cell simulation (:mod:`lvibra.sim.cell`) runs these agents against the physical cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.cell.layout import Controller
from lvibra.motion.primitive import Step
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import CAMERA, MANIPULATOR
from lvibra.society.messages import Kind, Message

if TYPE_CHECKING:
    from lvibra.sim.timeline import Timeline

WORK = {
    "cleaning": (Content.TRASH, Content.PIECE_TRASH),
    "assembly": (Content.PIECE,),
}
"""What each worker looks for on the table."""


@dataclass
class CellState:
    """The physical cell: the arm's configuration and location, the table, the clock."""

    model: object
    location: int
    table: TableState
    q: np.ndarray
    now: float = 0.0
    packed: int = 0
    """Pieces placed in the pack bin so far."""


@dataclass
class Job:
    """One action of a worker as the arm executes it: its steps, from the arm's state."""

    agent: str
    action: str
    """``"move"``, ``"assemble"`` or ``"clean"``."""
    cell: int
    steps: list[Step]
    start: str
    end: str
    """Location names it starts and ends at."""
    end_location: int
    failed: bool = False
    """True once an assemble found no piece (the rest of its steps are dropped)."""

    @property
    def label(self) -> str:
        """``"move home->c0"``, ``"assemble c0"``, ..."""
        return f"move {self.start}->{self.end}" if self.action == "move" else f"{self.action} c{self.cell}"


class WorkerAgent(AutonomousAgent):
    """Cleaning or assembly: requests the arm while it has work, acts on the nearest cell."""

    def __init__(
        self, name: str, cell: CellState, timeline: Timeline, on_goals_only: bool = False,
    ) -> None:
        super().__init__(name, primitives={"plan": self.plan_jobs})
        self.cell = cell
        self.timeline = timeline
        self.wants = WORK[name]
        self.on_goals_only = on_goals_only
        """Under dynamic authority a worker acts only on the control agent's goals."""
        self.goal: int | None = None

    def work(self) -> list[int]:
        """Cells to act on: the goal, or those the world model shows with this agent's work."""
        if self.goal is not None:
            return [self.goal]
        table = self.world.facts.get("table")
        if table is None or self.on_goals_only:
            return []
        return [i for i, c in enumerate(table.cells) if c in self.wants]

    def still_wanted(self, cell: int) -> bool:
        """True while the world model still shows this agent's work at ``cell`` (a clean at a
        piece with trash on it, an assemble at a clean piece)."""
        table = self.world.facts.get("table")
        return table is not None and table.cells[cell] in self.wants

    def on_message(self, message: Message) -> None:
        super().on_message(message)
        if message.kind is Kind.GOAL:
            self.goal = int(message.content["cell"])
        elif message.kind is Kind.GRANT and message.resource == MANIPULATOR:
            self.timeline.add(self.cell.now, "grant", self.name, resource=MANIPULATOR)
        elif message.kind is Kind.PREEMPT and message.resource == MANIPULATOR:
            self.timeline.add(self.cell.now, "preempt", self.name, resource=MANIPULATOR, by=message.sender)

    def want_arm(self) -> None:
        """Ask for the manipulator when there is work and it is not held already."""
        if self.work() and MANIPULATOR not in self.held:
            self.request(MANIPULATOR)

    def plan_jobs(self) -> list[Job]:
        """Holding the arm: move to the nearest work cell (unless there already), then act."""
        cell, model = self.cell, self.cell.model
        todo = self.work()
        self.goal = None
        if not todo:
            return []
        move_s = model.move_s  # type: ignore[attr-defined]
        target = min(todo, key=lambda i: (0.0 if cell.location == i + 1 else move_s[cell.location][i], i))
        names = model.locations  # type: ignore[attr-defined]
        jobs = []
        if cell.location != target + 1:
            move = model.moves[cell.location][target]  # type: ignore[attr-defined]
            jobs.append(Job(self.name, "move", target, list(move.steps), move.start, move.end, target + 1))
        if self.name == "assembly":
            primitive = model.assembles[target]  # type: ignore[attr-defined]
            end = len(names) - 1
        else:
            primitive = model.cleans[target]  # type: ignore[attr-defined]
            end = target + 1
        jobs.append(Job(self.name, primitive.action, target, list(primitive.steps), primitive.start, primitive.end, end))
        return jobs

    def report(self) -> None:
        """After its jobs: tell everyone the table as the arm left it, give the arm back."""
        cell = self.cell
        self.timeline.add(cell.now, "world_update", self.name, table=str(cell.table))
        self.world.update({"table": cell.table})
        self.communicator.send(Kind.INFORM, "*", table=cell.table)
        self.release(MANIPULATOR)
        self.timeline.add(cell.now, "release", self.name, resource=MANIPULATOR)


class CameraAgent(AutonomousAgent):
    """Reads the table (the shared camera) into every agent's world model."""

    def __init__(self, cell: CellState, timeline: Timeline) -> None:
        super().__init__("camera", primitives={"look": lambda: cell.table})
        self.cell = cell
        self.timeline = timeline

    def look(self) -> None:
        """Take the camera, read the table, tell everyone, give the camera back."""
        self.request(CAMERA)
        table = self.primitives["look"]()
        self.timeline.add(self.cell.now, "world_update", self.name, table=str(table))
        self.communicator.send(Kind.INFORM, "*", table=table)
        self.release(CAMERA)


class CollisionAgent(AutonomousAgent):
    """Watches the separation between the arm and people; takes the manipulator when it
    drops to the protective separation distance, gives it back when they have gone. The
    simulator does its sensing (FCL distance and S_p at every control tick)."""

    def __init__(self, cell: CellState, timeline: Timeline) -> None:
        super().__init__("collision")
        self.cell = cell
        self.timeline = timeline

    def on_message(self, message: Message) -> None:
        super().on_message(message)
        if message.kind is Kind.GRANT and message.resource == MANIPULATOR:
            self.timeline.add(self.cell.now, "grant", self.name, resource=MANIPULATOR)

    def stop(self, distance: float, protective: float) -> None:
        """A person is at ``distance`` <= S_p = ``protective`` [m]: take the arm (rule 2)."""
        self.world.update({"human_near": True, "separation_m": distance})
        self.request(MANIPULATOR)

    def clear(self) -> None:
        """The person has gone: give the arm back."""
        self.world.update({"human_near": False})
        self.release(MANIPULATOR)
        self.timeline.add(self.cell.now, "release", self.name, resource=MANIPULATOR)


class ControlAgent(AutonomousAgent):
    """L-VIBRA's control agent: a policy decides who acts next, the authority follows.

    The policy maps the state (arm location index, table) to an MDP action index: a callable
    (``lvibra.learning`` controllers), or any object with an ``act(location, table)`` method."""

    def __init__(self, cell: CellState, policy: Controller | object) -> None:
        super().__init__("control")
        self.cell = cell
        act = policy if callable(policy) else getattr(policy, "act", None)
        if not callable(act):
            raise LvibraError(
                f"a policy must be callable or have an act(location, table) method; got {type(policy).__name__}"
            )
        self.policy: Controller = act

    def decide(self) -> str | None:
        """Pick the next work action from the policy (skipping moves: the worker moves
        itself); give that worker authority over the other and its GOAL. Returns its name."""
        cell, n = self.cell, self.cell.model.n_cells  # type: ignore[attr-defined]
        location, table = cell.location, cell.table
        for _ in range(4 * n + 4):
            action = self.policy(location, table)
            if action < n:
                location = action + 1
                continue
            here = location - 1
            if not 0 <= here < n:
                raise LvibraError(f"control: the policy chose a work action away from the cells (location {location})")
            worker = "assembly" if action == n else "cleaning"
            other = "cleaning" if worker == "assembly" else "assembly"
            assert self.authority is not None
            self.authority.set(MANIPULATOR, worker, 2)
            self.authority.set(MANIPULATOR, other, 1)
            self.communicator.send(Kind.GOAL, worker, cell=here)
            return worker
        raise LvibraError("control: the policy keeps moving without acting")
