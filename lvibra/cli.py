"""The ``lvibra`` command line: parses, calls the library, prints.

Errors in what the user gave (a cell file, an argument, a file) print one line on stderr and
exit with status 2; files are written atomically, so a failure never leaves half a file.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from lvibra.errors import LvibraError

app = typer.Typer(
    help="L-VIBRA: plan, learn and simulate a robot assembly cell with real kinematics.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
cell_app = typer.Typer(help="Inspect a cell and export its motion model.", no_args_is_help=True)
app.add_typer(cell_app, name="cell")

CellOption = Annotated[
    str, typer.Option("--cell", help="Shipped cell name (panda, ur5) or path to a cell .toml.")
]
RowsOption = Annotated[Optional[int], typer.Option("--rows", help="Grid rows (overrides the file).")]
ColsOption = Annotated[Optional[int], typer.Option("--cols", help="Grid columns (overrides the file).")]
CacheOption = Annotated[
    bool, typer.Option("--cache/--no-cache", help="Use the on-disk motion-model cache.")
]


def _echo(text: str = "") -> None:
    typer.echo(text)


@app.command()
def robots() -> None:
    """List the shipped cell files with robot, degrees of freedom and default grid."""
    from lvibra.cell.spec import available_cells, load_cell

    _echo(f"{'cell':<8} {'robot URDF':<46} {'DoF':>3}  grid")
    for name in available_cells():
        spec = load_cell(name)
        _echo(f"{name:<8} {spec.robot.urdf:<46} {len(spec.robot.home):>3}  {spec.grid.rows}x{spec.grid.cols}")


@cell_app.command("show")
def cell_show(
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    cache: CacheOption = True,
) -> None:
    """Show the grid, every location's pose and IK status, action durations and Q-table size."""
    import pinocchio as pin

    from lvibra.cell.spec import load_cell
    from lvibra.cell.table import N_CONTENTS, q_table_size
    from lvibra.kinematics.robot import Robot, tool_down_rotation
    from lvibra.motion.model import build_motion_model

    spec = load_cell(cell, rows, cols)
    model = build_motion_model(spec, cache=cache)
    robot = Robot(spec)
    n = model.n_cells
    _echo(f"cell {spec.name}: {spec.robot.urdf} ({robot.dof} DoF), tool frame {spec.robot.tool_frame}")
    _echo(f"grid {model.rows}x{model.cols}, pitch {spec.grid.pitch} m, cells c{{row*cols+col}}:")
    for r in range(model.rows):
        _echo("  " + "  ".join(f"c{r * model.cols + c:<3}" for c in range(model.cols)))
    _echo("")
    _echo(f"{'location':<9} {'x [m]':>7} {'y [m]':>7} {'z [m]':>7}   IK status")
    target_rotation = tool_down_rotation(spec.motion.tool_yaw)
    for i, name in enumerate(model.locations):
        xyz = model.location_xyz[i]
        pose = robot.tool_pose(model.location_q[i])
        if i == 0:
            status = "given (home configuration)"
        else:
            e_p = np.linalg.norm(pose.translation - xyz) * 1000
            e_r = np.linalg.norm(pin.log3(target_rotation @ pose.rotation.T))
            status = f"solved: {e_p:.3f} mm, {e_r:.4f} rad"
        _echo(f"{name:<9} {xyz[0]:7.3f} {xyz[1]:7.3f} {xyz[2]:7.3f}   {status}")
    _echo("")
    moves = model.move_s[model.move_s > 0]
    _echo("durations [s]        min     mean      max")
    for label, values in (
        ("moveTo", moves),
        ("assemble", model.assemble_s),
        ("assemble (failed)", model.assemble_fail_s),
        ("clean", model.clean_s),
    ):
        _echo(f"{label:<18} {values.min():7.3f}  {values.mean():7.3f}  {values.max():7.3f}")
    source = "cache" if model.stats is None else f"built in {model.stats.total_s:.2f} s"
    _echo(f"motion model: {len(model.primitives())} primitives, {source}")
    _echo("")
    n_actions = n + 2
    _echo(
        f"Q-table (paper, N x C^N x Na): {n} x {N_CONTENTS}^{n} x {n_actions} = "
        f"{n * N_CONTENTS**n * n_actions:,}"
    )
    _echo(
        f"Q-table (lvibra MDP, locations x C^N x actions): {n + 2} x {N_CONTENTS}^{n} x "
        f"{n_actions} = {q_table_size(n, n + 2, n_actions):,}"
    )


@cell_app.command("export-model")
def cell_export_model(
    output: Annotated[Path, typer.Option("-o", "--output", help="Motion-model JSON to write.")],
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    trajectories: Annotated[
        Optional[Path],
        typer.Option(
            "--trajectories",
            help="Also write every primitive's sampled trajectory (.json or .csv), joined "
            "into one continuous tour from home.",
        ),
    ] = None,
    cache: CacheOption = True,
) -> None:
    """Export the motion model (locations, IK joints, durations) as JSON."""
    from lvibra.cell.spec import load_cell
    from lvibra.export import write_json, write_trajectory
    from lvibra.motion.model import build_motion_model

    for path in (output, trajectories):
        if path is not None and not (path.parent if str(path.parent) else Path(".")).is_dir():
            raise LvibraError(f"cannot write {path}: folder {path.parent} does not exist")
    if trajectories is not None and trajectories.suffix.lower() not in (".json", ".csv"):
        raise LvibraError(f"--trajectories {trajectories}: use a .json or .csv name")
    model = build_motion_model(load_cell(cell, rows, cols), cache=cache)
    write_json(output, model.to_export_dict())
    _echo(f"wrote {output}")
    if trajectories is not None:
        trajectory = model.trajectory(model.tour())
        write_trajectory(trajectories, trajectory)
        _echo(
            f"wrote {trajectories}: {len(trajectory.t)} samples, {trajectory.duration:.3f} s, "
            f"{len(trajectory.segments)} segments"
        )


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit: 0 on success, 2 on a usage or input error, 130 on Ctrl-C."""
    try:
        app(args=argv, prog_name="lvibra")  # exits itself (usage errors exit 2)
    except LvibraError as exc:
        typer.echo(f"lvibra: error: {exc}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("lvibra: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
