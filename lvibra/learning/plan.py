"""Plans: an action sequence executed on the kinematic cell, with its real durations."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from lvibra.cell.layout import ActionKind, Controller
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.mdp import step
from lvibra.learning.modes import Solver
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive
from lvibra.motion.trajectory import Trajectory


@dataclass(frozen=True)
class PlanStep:
    """One executed action."""

    action: ActionKind
    """MOVE, ASSEMBLE or CLEAN (the decision; a failed assemble's primitive says so)."""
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
    solver: Solver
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

    def trajectory(self, model: MotionModel) -> Trajectory:
        """The whole executed joint trajectory."""
        return model.trajectory([s.primitive for s in self.steps])


def execute(model: MotionModel, table: TableState, actions: Iterable[int], solver: Solver) -> Plan:
    """Run ``actions`` (in the :class:`Layout`'s encoding) from the start location (home)."""
    layout = model.layout
    location, current = layout.start_location, table
    steps = []
    for a in actions:
        result = step(model, location, current, a)
        if result.primitive is None:
            what = "has no cell to act on" if result.outcome.cell < 0 else "does nothing"
            raise LvibraError(f"{solver}: action {a} {what} at {layout.locations[location]}")
        kind = layout.action_kind(a)
        steps.append(PlanStep(kind, layout.cell_names[result.outcome.cell], result.seconds,
                              result.primitive, result.table))
        location, current = result.location, result.table
    return Plan(table, tuple(steps), current.done, solver)


def run_controller(
    model: MotionModel, table: TableState, controller: Controller, solver: Solver, max_steps: int = 0
) -> Plan:
    """Let ``controller(location, table) -> action`` act from home until no piece is left, for
    at most ``max_steps`` actions (0: the layout's step limit).

    The controller is deterministic and so is the cell: coming back to a state it was in means
    it would go round forever, so the plan stops there and says so.
    """
    layout = model.layout
    limit = layout.steps_allowed(max_steps)
    location, current = layout.start_location, table
    actions: list[int] = []
    seen = {(location, current)}
    reason = ""
    while not current.done:
        if len(actions) >= limit:
            reason = f"{solver} did not finish in {limit} actions"
            break
        a = controller(location, current)
        actions.append(a)
        result = step(model, location, current, a)
        if not result.valid:
            raise LvibraError(f"{solver} chose an action that does nothing ({a}) at location {location}")
        location, current = result.location, result.table
        if (location, current) in seen:
            reason = (f"{solver} goes round in a loop: after {len(actions)} actions it is back at "
                      f"{layout.locations[location]} over [{current}]")
            break
        seen.add((location, current))
    plan = execute(model, table, actions, solver)
    return Plan(plan.start, plan.steps, plan.done, solver, reason)
