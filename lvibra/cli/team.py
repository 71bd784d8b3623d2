"""``lvibra plan`` on a two-arm cell."""

from __future__ import annotations

from pathlib import Path

from lvibra.cli.app import echo, status
from lvibra.errors import LvibraError
from lvibra.io import dumps_json
from lvibra.learning.modes import Solver


def plan_team_command(cell: str, rows: int | None, cols: int | None, table: str, solver: Solver, policy: Path | None,
               export: Path | None, json_output: bool, cache: bool) -> None:
    """``lvibra plan`` on a two-arm cell."""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.cell.table import TableState
    from lvibra.io import write_json
    from lvibra.learning.game import build_team
    from lvibra.learning.team_plan import export_dict, plan_team

    if solver is Solver.POLICY:
        raise LvibraError("--solver policy on a two-arm cell needs a two-arm policy file; lvibra train does not "
                          "write one yet: use exact, greedy, fixed or one-arm")
    if policy is not None:
        raise LvibraError(f"--policy is only used by --solver policy, not by {solver.value}")
    if export is not None and export.suffix.lower() != ".json":
        raise LvibraError(f"--export {export}: a two-arm trajectory is written as JSON; use a .json name")
    spec = load_shared_cell(cell, rows, cols)
    start = TableState.parse(table, spec.grid.rows, spec.grid.cols)
    team = build_team(spec, cache=cache)
    plan = plan_team(team, start, solver.value)
    if export is not None:
        write_json(export, export_dict(team, plan))
        status(f"wrote {export}")
    if json_output:
        echo(dumps_json(plan.to_dict()))
        return
    echo(f"plan for [{start}] on {spec.name} {spec.grid.rows}x{spec.grid.cols}, arms {' and '.join(spec.arm_names)}, "
         f"solver {solver}, both starting at home")
    width = max(len(n) for n in spec.arm_names)
    for k, a in enumerate(plan.actions, 1):
        echo(f"{k:3d}. {a.arm:<{width}} {a.action:<13} {a.cell:<4} {a.t0:8.3f} -> {a.t1:8.3f} s")
    end = f"makespan {plan.total_s:.3f} s (the last piece packed)" if plan.done else f"stopped at {plan.total_s:.3f} s"
    echo(f"{'done' if plan.done else 'NOT done'}: {end}" + (f"; {plan.reason}" if plan.reason else ""))
