"""One-arm plans: an action sequence of the cell MDP executed on the kinematic cell, with its
real durations, into a :class:`~lvibra.task.play.Plan` (the plan of any number of arms)."""

from __future__ import annotations

from collections.abc import Iterable

from lvibra.cell.layout import Controller
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.mdp import step
from lvibra.learning.modes import Solver
from lvibra.motion.model import MotionModel
from lvibra.task.play import Plan, PlanStep


def execute(model: MotionModel, table: TableState, actions: Iterable[int], solver: Solver) -> Plan:
    """Run ``actions`` (in the :class:`Layout`'s encoding) from the start location (home)."""
    layout = model.layout
    location, current, now = layout.start_location, table, 0.0
    steps = []
    for a in actions:
        result = step(model, location, current, a)
        if result.primitive is None:
            what = "has no cell to act on" if result.outcome.cell < 0 else "does nothing"
            raise LvibraError(f"{solver}: action {a} {what} at {layout.locations[location]}")
        kind = layout.action_kind(a)
        steps.append(PlanStep("", kind, layout.cell_names[result.outcome.cell], now, now + result.seconds,
                              result.seconds, result.primitive, result.table))
        location, current, now = result.location, result.table, now + result.seconds
    return Plan(table, tuple(steps), current.done, float(sum(s.duration_s for s in steps)), solver)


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
    return Plan(plan.start, plan.steps, plan.done, plan.total_s, solver, reason)
