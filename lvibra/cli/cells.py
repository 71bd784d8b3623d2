"""``lvibra robots``, ``lvibra cell show`` and ``lvibra cell export-model``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from lvibra.cli.app import (
    CacheOption,
    CellOption,
    ColsOption,
    RowsOption,
    app,
    cell_app,
    cell_file,
    check_output,
    echo,
    status,
)
from lvibra.io import check_distinct
from lvibra.motion.trajectory import FORMATS

if TYPE_CHECKING:
    from lvibra.cell.spec import CellSpec
    from lvibra.kinematics.robot import Robot
    from lvibra.motion.model import MotionModel


@app.command()
def robots() -> None:
    """List the shipped cell files with arm count, robot, degrees of freedom and default grid."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell
    from lvibra.cell.spec import available_cells

    names = available_cells()
    width = max(8, *(len(n) for n in names))
    echo(f"{'cell':<{width}} {'arms':>4}  {'robot URDF':<46} {'DoF':>3}  grid")
    for name in names:
        spec = load_any_cell(name)
        arms = spec.arm_cells if isinstance(spec, SharedCellSpec) else (spec,)
        urdfs = sorted({a.robot.urdf for a in arms})
        dofs = "/".join(sorted({str(len(a.robot.home)) for a in arms}))
        echo(f"{name:<{width}} {len(arms):>4}  {', '.join(urdfs):<46} {dofs:>3}  {spec.grid.rows}x{spec.grid.cols}")


@cell_app.command("show")
def cell_show(
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    cache: CacheOption = True,
) -> None:
    """Show the grid, every arm's location poses with their IK status and its action durations,
    the conflicts of every two arms, and the Q-table sizes."""
    from lvibra.cell.layout import paper_q_table_size
    from lvibra.cell.shared import SharedCellSpec, load_any_cell
    from lvibra.cell.table import N_CONTENTS
    from lvibra.kinematics.robot import Robot
    from lvibra.task.build import build_team

    spec = load_any_cell(cell, rows, cols)
    several = isinstance(spec, SharedCellSpec)
    cells = spec.arm_cells if isinstance(spec, SharedCellSpec) else (spec,)
    team = build_team(spec, cache=cache)
    robots = [Robot(c) for c in cells]
    model = team.models[0]

    def robot_line(k: int) -> str:
        return f"{cells[k].robot.urdf} ({robots[k].dof} DoF), tool frame {cells[k].robot.tool_frame}"

    echo(f"cell {spec.name}: " + (f"{len(cells)} arms ({', '.join(team.names)})" if several else robot_line(0)))
    echo(f"grid {model.rows}x{model.cols}, pitch {spec.grid.pitch} m, cells c{{row*cols+col}}:")
    for r in range(model.rows):
        echo(("  " + "  ".join(f"{name:<4}" for name in model.cell_names[r * model.cols : (r + 1) * model.cols])).rstrip())
    for k, name in enumerate(team.names):
        echo("")
        if several:
            x, y, z = cells[k].robot.base_pose[:3]
            echo(f"arm {name}: {robot_line(k)}, base at ({x:g}, {y:g}, {z:g}) m")
        _show_arm(cells[k], team.models[k], robots[k])
    echo("")
    for pair in team.pairs:
        echo(f"conflicts {' / '.join(pair.arms)}: {int(pair.table.sum()):,} of {pair.table.size:,} pairs of "
             f"activities may not run at the same time")
    layout, n = model.layout, model.n_cells
    if not several:
        echo(f"Q-table (paper, N x C^N x Na): {n} x {N_CONTENTS}^{n} x {layout.n_actions} = {paper_q_table_size(n):,}")
    echo(f"Q-table (lvibra MDP, locations x C^N x actions): {layout.n_locations} x {N_CONTENTS}^{n} x "
         f"{layout.n_actions} = {layout.q_table_size():,}" + (" (one arm's)" if several else ""))


def _show_arm(spec: CellSpec, model: MotionModel, robot: Robot) -> None:
    """One arm's part of ``cell show``: its locations with their IK status, its durations."""
    from lvibra.motion.report import location_status

    echo(f"{'location':<9} {'x [m]':>7} {'y [m]':>7} {'z [m]':>7}   IK status")
    for loc in location_status(spec, model, robot):
        if loc.given:
            status = "given (home configuration)"
        else:
            status = f"solved: {loc.position_error_m * 1000:.3f} mm, {loc.rotation_error_rad:.4f} rad"
        echo(f"{loc.name:<9} {loc.xyz[0]:7.3f} {loc.xyz[1]:7.3f} {loc.xyz[2]:7.3f}   {status}")
    echo("")
    moves = model.move_s[model.move_s > 0]
    echo("durations [s]        min     mean      max")
    for label, values in (
        ("moveTo", moves),
        ("assemble", model.assemble_s),
        ("assemble (failed)", model.assemble_fail_s),
        ("clean", model.clean_s),
    ):
        echo(f"{label:<18} {values.min():7.3f}  {values.mean():7.3f}  {values.max():7.3f}")
    source = "cache" if model.stats is None else f"built in {model.stats.total_s:.2f} s"
    echo(f"motion model: {len(model.primitives())} primitives, {source}")


@cell_app.command("export-model")
def cell_export_model(
    output: Annotated[Path, typer.Option("-o", "--output", help="Motion-model JSON to write.")],
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    trajectories: Annotated[
        Path | None,
        typer.Option(
            "--trajectories",
            help="Also write every primitive's sampled trajectory (.json or .csv), joined "
            "into one continuous tour from home.",
        ),
    ] = None,
    cache: CacheOption = True,
) -> None:
    """Export the motion model (locations, IK joints, durations) as JSON; on a cell of several
    arms, each arm's model and the conflict table of every pair."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell
    from lvibra.errors import LvibraError
    from lvibra.io import write_json
    from lvibra.motion.trajectory import write_trajectory
    from lvibra.task.build import build_team

    check_output(output, "-o")
    check_output(trajectories, "--trajectories", FORMATS)
    check_distinct({"-o": output, "--trajectories": trajectories}, {"--cell": cell_file(cell)})
    spec = load_any_cell(cell, rows, cols)
    several = isinstance(spec, SharedCellSpec)
    if several and trajectories is not None:  # before the build
        raise LvibraError("--trajectories exports one arm's tour; for a cell of several arms use "
                          "lvibra plan --cell ... --export TRAJ.json")
    team = build_team(spec, cache=cache)
    if several:
        write_json(output, {"cell": spec.name, "rows": spec.grid.rows, "cols": spec.grid.cols,
                            "arms": [m.to_export_dict() for m in team.models],
                            "conflicts": [pair.to_export_dict(team.activities) for pair in team.pairs]})
        pairs = ", ".join(f"{'-'.join(p.arms)} {int(p.table.sum()):,} of {p.table.size:,}" for p in team.pairs)
        status(f"wrote {output}: {len(team.models)} arms; activity pairs that conflict: {pairs}")
        return
    model = team.models[0]  # the one arm's document is its model's
    write_json(output, model.to_export_dict())
    status(f"wrote {output}")
    if trajectories is not None:
        trajectory = model.trajectory(model.tour())
        write_trajectory(trajectories, trajectory)
        status(
            f"wrote {trajectories}: {len(trajectory.t)} samples, {trajectory.duration:.3f} s, "
            f"{len(trajectory.segments)} segments"
        )
