"""One entry point for planning a start table with any solver."""

from __future__ import annotations

from pathlib import Path

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.baselines import CONTROLLERS
from lvibra.learning.exact import solve_table
from lvibra.learning.plan import Plan, execute, run_controller

SOLVERS = ("exact", "greedy", "fixed", "policy")


def policy_controller(spec, model, path: Path | str):
    """A controller that follows a learned time-reward policy file."""
    from lvibra.learning.policy import load_policy

    policy = load_policy(path)
    policy.check_matches(spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, "time")
    configs = 4**model.n_cells

    def act(location: int, table: TableState) -> int:
        return int(policy.greedy[location * configs + table.encode()])

    return act


def plan_table(spec, model, table: TableState, solver: str, policy: Path | str | None = None) -> Plan:
    """The plan of ``solver`` for ``table``, the arm starting at home."""
    if solver not in SOLVERS:
        raise LvibraError(f"--solver {solver!r} is unknown; use one of: {', '.join(SOLVERS)}")
    if table.done:
        return Plan(table, (), True, solver)
    if solver == "exact":
        optimal = solve_table(model, table)
        return execute(model, table, optimal.actions, "exact")
    if solver == "policy":
        if policy is None:
            raise LvibraError("--solver policy needs --policy FILE (a file written by lvibra train)")
        return run_controller(model, table, policy_controller(spec, model, policy), "policy")
    if policy is not None:
        raise LvibraError(f"--policy is only used with --solver policy, not {solver}")
    return run_controller(model, table, CONTROLLERS[solver](model), solver)
