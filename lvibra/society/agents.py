"""The agents of the assembly cell and a society that runs a task with them (no humans yet).

* The camera agent reads the table into everyone's world model (INFORM "table").
* The cleaning and the assembly agents each want the manipulator whenever they have work: the
  cleaning agent while a cell holds trash (T or PT), the assembly agent while a cell holds a
  clean piece. Holding it, an agent moves to its nearest such cell, acts, informs the new
  table and releases. Who gets the arm is decided only by the resource protocol and the
  authority structure.
* ``fixed`` authority (VIBRA): cleaning outranks assembly, so trash is cleaned wherever it is
  before assembly proceeds.
* ``dynamic`` authority (L-VIBRA): the control agent asks its policy (state -> action, the
  MDP's action indices) what to do next, and before each action raises the agent that does it
  above the other one on the manipulator, then sends it the GOAL. Trash that blocks nothing is
  left alone when the policy says so.

Every grant, release, action start and end and world update goes into the timeline with the
simulated time, which advances by the durations of the executed motions.
"""

from __future__ import annotations

from dataclasses import dataclass

from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.baselines import Controller
from lvibra.learning.mdp import step
from lvibra.sim.timeline import Timeline
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import CAMERA, MANIPULATOR, AuthorityStructure, fixed_authority
from lvibra.society.messages import Kind, Message
from lvibra.society.society import SpecialAgent



@dataclass
class CellState:
    """The physical cell: where the arm is and what lies on the table; the clock."""

    model: object
    location: int
    table: TableState
    now: float = 0.0


class WorkerAgent(AutonomousAgent):
    """Cleaning or assembly: requests the arm while it has work, acts on the nearest cell."""

    def __init__(
        self, name: str, cell: CellState, timeline: Timeline, wants: tuple[Content, ...], action: int,
        on_goals_only: bool = False,
    ) -> None:
        super().__init__(name, primitives={"act": self.act})
        self.cell = cell
        self.timeline = timeline
        self.wants = wants
        self.action = action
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

    def act(self) -> None:
        """Holding the arm: move to the nearest work cell, act there, tell everyone, release."""
        cell, model = self.cell, self.cell.model
        todo = self.work()
        self.goal = None
        if todo:
            move_s = model.move_s  # type: ignore[attr-defined]
            target = min(todo, key=lambda i: (0.0 if cell.location == i + 1 else move_s[cell.location][i], i))
            moves = [target] if cell.location != target + 1 else []
            for action in moves + [self.action]:
                kind = "move" if action < model.n_cells else ("assemble" if action == model.n_cells else "clean")  # type: ignore[attr-defined]
                self.timeline.add(cell.now, "action_start", self.name, action=kind, cell=f"c{target}")
                location, table, seconds, valid = step(model, cell.location, cell.table, action)
                if not valid:
                    raise LvibraError(f"{self.name}: {kind} at location {cell.location} does nothing")
                cell.now += seconds
                cell.location, cell.table = location, table
                self.timeline.add(cell.now, "action_end", self.name, action=kind, cell=f"c{target}", duration_s=seconds)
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


class ControlAgent(AutonomousAgent):
    """L-VIBRA's control agent: a policy decides who acts next, the authority follows."""

    def __init__(self, cell: CellState, policy: Controller) -> None:
        super().__init__("control")
        self.cell = cell
        self.policy = policy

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


@dataclass(frozen=True)
class TaskResult:
    """How a society finished a task."""

    done: bool
    total_s: float
    table: TableState
    timeline: Timeline
    actions: list[dict[str, object]]


def run_task(model, table: TableState, authority: str = "fixed", policy: Controller | None = None, max_actions: int = 0) -> TaskResult:
    """Run the society on ``table`` from home until no piece is left."""
    if authority not in ("fixed", "dynamic"):
        raise LvibraError(f"--authority {authority!r} is unknown; use fixed or dynamic")
    if authority == "dynamic" and policy is None:
        raise LvibraError("dynamic authority needs a policy (state -> action)")
    structure: AuthorityStructure = fixed_authority()
    special = SpecialAgent(structure, {MANIPULATOR: True, CAMERA: False})
    cell = CellState(model, 0, table)
    timeline = Timeline()
    n = model.n_cells
    dynamic = authority == "dynamic"
    cleaning = WorkerAgent("cleaning", cell, timeline, (Content.TRASH, Content.PIECE_TRASH), n + 1, dynamic)
    assembly = WorkerAgent("assembly", cell, timeline, (Content.PIECE,), n, dynamic)
    workers = {"cleaning": cleaning, "assembly": assembly}
    camera = CameraAgent(cell, timeline)
    for agent in (cleaning, assembly, camera):
        special.add(agent)
    control = None
    if dynamic:
        control = ControlAgent(cell, policy)  # type: ignore[arg-type]
        special.add(control)
    society = special.society
    assert society is not None
    camera.look()
    society.deliver()
    limit = max_actions or 10 * n + 10
    rounds = 0
    while not cell.table.done and rounds < limit:
        rounds += 1
        society.now = cell.now
        if control is not None:
            control.decide()
            society.deliver()
        # Everyone with work asks at the same instant; the protocol settles who holds the arm.
        for worker in (assembly, cleaning):
            worker.want_arm()
        society.deliver()
        holder = society.protocol.holder(MANIPULATOR)
        if holder is None:
            break  # nobody has work left that it can do
        workers[holder].act()
        society.now = cell.now
        society.deliver()
    actions = [
        {"agent": e.agent, "action": e.detail["action"], "cell": e.detail["cell"],
         "t0": round(e.t - e.detail["duration_s"], 9), "t1": e.t}
        for e in timeline.events if e.kind == "action_end"
    ]
    special.destroy()
    return TaskResult(cell.table.done, cell.now, cell.table, timeline, actions)
