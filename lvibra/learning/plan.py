"""Plans: an action sequence executed on the kinematic cell, with its real durations."""

from __future__ import annotations

from dataclasses import dataclass

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.baselines import Controller
from lvibra.learning.mdp import step
from lvibra.motion.primitive import Primitive
from lvibra.motion.trajectory import Trajectory


@dataclass(frozen=True)
class PlanStep:
    """One executed action."""

    action: str
    """``"move"``, ``"assemble"`` or ``"clean"``."""
    cell: str
    """The target cell of a move, or the cell acted on."""
    duration_s: float
    """Real duration from the motion model [s]."""
    primitive: Primitive
    """The motion that executes it."""
    table_after: TableState

    def to_dict(self) -> dict[str, object]:
        """``{"action", "cell", "duration_s"}`` (the ``plan --json`` form)."""
        return {"action": self.action, "cell": self.cell, "duration_s": self.duration_s}


@dataclass(frozen=True)
class Plan:
    """A whole task from a start table, the arm starting at home."""

    start: TableState
    steps: tuple[PlanStep, ...]
    done: bool
    """True when no piece is left at the end."""
    solver: str
    reason: str = ""
    """Why the plan stops before the task is done ("" when it is done)."""

    @property
    def total_s(self) -> float:
        """Task execution time [s]."""
        return float(sum(s.duration_s for s in self.steps))

    def to_dict(self) -> dict[str, object]:
        """The ``plan --json`` output."""
        out: dict[str, object] = {
            "done": self.done,
            "total_s": self.total_s,
            "actions": [s.to_dict() for s in self.steps],
        }
        if self.reason:
            out["reason"] = self.reason
        return out

    def trajectory(self, model) -> Trajectory:
        """The whole executed joint trajectory."""
        return model.trajectory([s.primitive for s in self.steps])


def execute(model, table: TableState, actions, solver: str) -> Plan:
    """Run ``actions`` (indices: moveTo c_j for j < N, assemble N, clean N+1) from home."""
    n = model.n_cells
    location, current = 0, table
    steps = []
    for a in actions:
        cell = a if a < n else location - 1
        if a >= n and not 0 <= cell < n:
            raise LvibraError(f"{solver}: action {a} at {model.locations[location]} has no cell to act on")
        name = model.cell_names[cell]
        before = current
        new_location, current, seconds, valid = step(model, location, current, a)
        if not valid:
            raise LvibraError(f"{solver}: action {a} does nothing at {model.locations[location]}")
        if a < n:
            primitive = model.move(model.locations[location], name)
            kind = "move"
        elif a == n:
            kind = "assemble"
            success = before.cells[cell] != current.cells[cell]
            primitive = model.assembles[cell] if success else model.assemble_fails[cell]
        else:
            kind = "clean"
            primitive = model.cleans[cell]
        steps.append(PlanStep(kind, name, seconds, primitive, current))
        location = new_location
    return Plan(table, tuple(steps), current.done, solver)


def run_controller(model, table: TableState, controller: Controller, solver: str, max_steps: int = 0) -> Plan:
    """Let ``controller(location, table) -> action`` act from home until no piece is left.

    The controller is deterministic and so is the cell: coming back to a state it was in means
    it would go round forever, so the plan stops there and says so.
    """
    limit = max_steps or 10 * model.n_cells + 10
    location, current = 0, table
    actions: list[int] = []
    seen = {(location, current)}
    reason = ""
    while not current.done:
        if len(actions) >= limit:
            reason = f"{solver} did not finish in {limit} actions"
            break
        a = controller(location, current)
        actions.append(a)
        location, current, _, valid = step(model, location, current, a)
        if not valid:
            raise LvibraError(f"{solver} chose an action that does nothing ({a}) at location {location}")
        if (location, current) in seen:
            reason = (f"{solver} goes round in a loop: after {len(actions)} actions it is back at "
                      f"{model.locations[location]} over [{current}]")
            break
        seen.add((location, current))
    plan = execute(model, table, actions, solver)
    return Plan(plan.start, plan.steps, plan.done, solver, reason)
