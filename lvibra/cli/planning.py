"""``lvibra plan`` on any cell: one path for one arm and several."""

from __future__ import annotations

from pathlib import Path

from lvibra.cli.app import Outputs, echo
from lvibra.io import dumps_json
from lvibra.learning.modes import Solver


def run_plan(cell: str, rows: int | None, cols: int | None, table: str, solver: Solver, policy: Path | None,
             outputs: Outputs, cache: bool, time_limit_s: float | None = None, search: int | None = None) -> None:
    """Plan ``table`` with ``solver`` on ``cell`` and write ``outputs`` (every option checked)."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell
    from lvibra.cell.table import TableState
    from lvibra.cli.team import check_team_export, export_paths
    from lvibra.learning.solve import plan_cell

    spec = load_any_cell(cell, rows, cols)
    several = isinstance(spec, SharedCellSpec)
    if several:
        check_team_export(outputs.export)  # before any work
    start = TableState.parse(table, spec.grid.rows, spec.grid.cols)
    plan, team, paths = plan_cell(spec, start, solver, policy, cache, time_limit_s, search)
    if outputs.export is not None:
        export_paths(outputs.export, spec, team, paths, outputs.tool_path)
    if outputs.html is not None:
        from lvibra.cli.replay import write_html
        from lvibra.viz.replay import replay_of_paths

        cells = spec.arm_cells if isinstance(spec, SharedCellSpec) else (spec,)
        write_html(outputs.html, replay_of_paths(cells, paths, start, team.names if several else ("",),
                                                 f"plan [{start}] on {spec.name}, solver {solver}"))
    if outputs.json:
        echo(dumps_json(plan.to_dict()))
        return
    grid = f"{spec.name} {spec.grid.rows}x{spec.grid.cols}"
    if isinstance(spec, SharedCellSpec):
        echo(f"plan for [{start}] on {grid}, arms {', '.join(spec.arm_names)}, solver {solver}, each starting at home")
        width = max(len(n) for n in spec.arm_names)
        for k, a in enumerate(plan.steps, 1):
            echo(f"{k:3d}. {a.arm:<{width}} {a.action:<13} {a.cell:<4} {a.t0:8.3f} -> {a.t1:8.3f} s")
        end = f"makespan {plan.total_s:.3f} s (the last piece packed)" if plan.done else f"stopped at {plan.total_s:.3f} s"
        if plan.done and plan.optimal:
            end += "; proven minimal"
        elif plan.done and plan.lower_bound_s:
            end += (f"; best found within --time-limit, proven lower bound {plan.lower_bound_s:.3f} s "
                    f"(at most {100 * (plan.total_s / plan.lower_bound_s - 1):.1f} % above the minimum)")
    else:
        echo(f"plan for [{start}] on {grid}, solver {solver}, arm starting at home")
        for k, step in enumerate(plan.steps, 1):
            echo(f"{k:3d}. {step.action:<8} {step.cell:<4} {step.duration_s:7.3f} s   (t = {step.t1:7.3f} s)   "
                 f"table after: {step.table_after}")
        end = f"total {plan.total_s:.3f} s"
    echo(f"{'done' if plan.done else 'NOT done'}: {end}" + (f"; {plan.reason}" if plan.reason else ""))
