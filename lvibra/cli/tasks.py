"""``lvibra plan`` and ``lvibra simulate``: a task from a start table, planned or run by the society."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lvibra.cli.app import (
    CacheOption,
    CellOption,
    ColsOption,
    ExportOption,
    HtmlOption,
    JsonOption,
    Outputs,
    RowsOption,
    SafetyOption,
    SimulateRun,
    TableOption,
    ToolPathOption,
    app,
    cell_file,
    check_output,
    check_tool_path,
)
from lvibra.io import check_distinct
from lvibra.learning.modes import HUMAN_AWARE, Solver
from lvibra.motion.trajectory import FORMATS
from lvibra.sim.simulator import TIME_LIMIT_S
from lvibra.society.authority import Authority

BUILT_IN = (Solver.GREEDY, HUMAN_AWARE)
"""The control agent's policies that are not files."""


@app.command("plan")
def plan_command(
    table: TableOption,
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    solver: Annotated[Solver, typer.Option("--solver", help="Who plans the task.")] = Solver.EXACT,
    policy: Annotated[Path | None, typer.Option("--policy", help="Policy file for --solver policy.")] = None,
    export: ExportOption = None,
    tool_path: ToolPathOption = False,
    html: HtmlOption = None,
    json_output: JsonOption = False,
    time_limit: Annotated[float | None, typer.Option("--time-limit", help="Several arms, --solver exact or policy: search this many seconds at most; give the best plan found and a proven lower bound (lower_bound_s, optimal in --json). With policy it starts from the policy's plan (and --search's best) and completes plays with the policy.")] = None,
    search: Annotated[int | None, typer.Option("--search", help="Several arms, --solver policy with a neural policy: play this many rollouts of the policy at once (one per first move of the first arm, the rest sampled, seed 0) and keep the best plan, never worse than the policy's own; with --time-limit the search starts from it.")] = None,
    cache: CacheOption = True,
) -> None:
    """Plan the task for a start table and print the actions with their real durations."""
    from lvibra.cli.planning import run_plan

    check_output(export, "--export", FORMATS)
    check_tool_path(tool_path, export)
    check_output(html, "--html", (".html",))
    check_distinct({"--export": export, "--html": html}, {"--cell": cell_file(cell), "--policy": policy})
    run_plan(cell, rows, cols, table, solver, policy, Outputs(export, tool_path, html, json_output), cache, time_limit,
             search)


@app.command("simulate")
def simulate_command(
    table: TableOption,
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    authority: Annotated[Authority, typer.Option("--authority", help="fixed (VIBRA) or dynamic (L-VIBRA).")] = Authority.FIXED,
    policy: Annotated[str, typer.Option("--policy", help="For dynamic authority: greedy, human-aware (the piece whose predicted time to completion under the people in the cell is least; one arm), or a policy file from lvibra train.")] = Solver.GREEDY.value,
    humans: Annotated[float | None, typer.Option("--humans", help="People per minute (default: the cell file's humans.rate_per_min).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the people's arrivals, cells and deeds.")] = 0,
    time_limit: Annotated[float, typer.Option("--time-limit", help="Stop after this many simulated seconds.")] = TIME_LIMIT_S,
    safety: SafetyOption = None,
    timeline: Annotated[Path | None, typer.Option("--timeline", help="Write the timeline JSON.")] = None,
    gantt: Annotated[Path | None, typer.Option("--gantt", help="Write the Gantt chart PNG.")] = None,
    export: ExportOption = None,
    tool_path: ToolPathOption = False,
    html: HtmlOption = None,
    json_output: JsonOption = False,
    cache: CacheOption = True,
) -> None:
    """Run the agent society on a start table in the simulated cell, people coming in."""
    from lvibra.cell.shared import check_safety_mode
    from lvibra.sim.simulator import check_run

    check_output(export, "--export", FORMATS)
    check_tool_path(tool_path, export)
    check_output(timeline, "--timeline", (".json",))
    check_output(gantt, "--gantt", (".png",))
    check_output(html, "--html", (".html",))
    check_distinct({"--export": export, "--timeline": timeline, "--gantt": gantt, "--html": html},
                   {"--cell": cell_file(cell), "--policy": None if policy in BUILT_IN else Path(policy)})
    # --policy greedy is the default under either authority; any other value asks for dynamic.
    chosen = policy if authority is Authority.DYNAMIC or policy != Solver.GREEDY else None
    check_run(authority, chosen, humans, time_limit, seed)
    check_safety_mode(safety)
    from lvibra.cli.simulation import run_simulation

    run_simulation(cell, rows, cols, SimulateRun(table, authority, policy, humans, seed, time_limit, safety),
                   Outputs(export, tool_path, html, json_output, timeline, gantt), cache)
