"""The ``lvibra`` command line: parses, calls the library, prints.

Results go to stdout, progress and status ("wrote ...") to stderr. Errors in what the user
gave (a cell file, an argument, a file) print one line on stderr and exit with status 2; files
are written atomically, so a failure never leaves half a file. Defaults and validation come
from the library; the CLI only maps the library's parameter names to its flags.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from lvibra._version import __version__
from lvibra.errors import LvibraError, ParameterError, TrainingInterrupted
from lvibra.io import check_distinct, check_writable, dumps_json
from lvibra.learning.config import ENVS, EPISODES_PER_STATE, LARGE_ENVS, LARGE_STATES, MIN_EPISODES
from lvibra.learning.modes import Reward, ShapingName, Solver
from lvibra.learning.paper import TABLE1_EPISODES
from lvibra.sim.simulator import TIME_LIMIT_S
from lvibra.society.authority import Authority

HELP = {"help_option_names": ["-h", "--help"]}
app = typer.Typer(
    help="L-VIBRA: plan, learn and simulate a robot assembly cell with real kinematics.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings=HELP,
)
cell_app = typer.Typer(help="Inspect a cell and export its motion model.", no_args_is_help=True, context_settings=HELP)
app.add_typer(cell_app, name="cell")

FLAGS = {
    "rows": "--rows", "cols": "--cols", "solver": "--solver", "policy": "--policy", "reward": "--reward",
    "authority": "--authority", "episodes": "--episodes", "envs": "--envs", "alpha": "--alpha",
    "gamma": "--gamma", "shaping": "--shaping", "humans_per_min": "--humans", "time_limit_s": "--time-limit",
    "resume": "--resume", "seed": "--seed",
}
"""The library's parameter names as the CLI spells them (for ParameterError messages)."""


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"lvibra {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_show_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """L-VIBRA: plan, learn and simulate a robot assembly cell with real kinematics."""

CellOption = Annotated[
    str, typer.Option("--cell", help="Shipped cell name (panda, ur5) or path to a cell .toml.")
]
RowsOption = Annotated[Optional[int], typer.Option("--rows", help="Grid rows (overrides the file).")]
ColsOption = Annotated[Optional[int], typer.Option("--cols", help="Grid columns (overrides the file).")]
CacheOption = Annotated[
    bool, typer.Option("--cache/--no-cache", help="Use the on-disk motion-model cache.")
]


def _echo(text: str = "") -> None:
    """A result line (stdout)."""
    typer.echo(text)


def _status(text: str) -> None:
    """A status line (stderr), so piped results stay clean."""
    typer.echo(text, err=True)


def _check_output(path: Path | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """Fail before any work when ``path`` could not be written: wrong suffix, no such folder."""
    if path is None:
        return
    if suffixes and path.suffix.lower() not in suffixes:
        raise LvibraError(f"{option} {path}: use a {' or '.join(suffixes)} name")
    check_writable(path)


def _cell_file(cell: str) -> Path | None:
    """The file --cell names, when it is a path (a shipped cell's name is not)."""
    path = Path(cell)
    return path if path.suffix == ".toml" or path.exists() else None


def _count(n: int, one: str, many: str = "") -> str:
    return f"{n} {one if n == 1 else many or one + 's'}"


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
    from lvibra.cell.layout import paper_q_table_size
    from lvibra.cell.spec import load_cell
    from lvibra.cell.table import N_CONTENTS
    from lvibra.kinematics.robot import Robot
    from lvibra.motion.build import build_motion_model
    from lvibra.motion.report import location_status

    spec = load_cell(cell, rows, cols)
    model = build_motion_model(spec, cache=cache)
    robot = Robot(spec)
    n = model.n_cells
    _echo(f"cell {spec.name}: {spec.robot.urdf} ({robot.dof} DoF), tool frame {spec.robot.tool_frame}")
    _echo(f"grid {model.rows}x{model.cols}, pitch {spec.grid.pitch} m, cells c{{row*cols+col}}:")
    for r in range(model.rows):
        _echo("  " + "  ".join(f"{name:<4}" for name in model.cell_names[r * model.cols : (r + 1) * model.cols]))
    _echo("")
    _echo(f"{'location':<9} {'x [m]':>7} {'y [m]':>7} {'z [m]':>7}   IK status")
    for loc in location_status(spec, model, robot):
        if loc.given:
            status = "given (home configuration)"
        else:
            status = f"solved: {loc.position_error_m * 1000:.3f} mm, {loc.rotation_error_rad:.4f} rad"
        _echo(f"{loc.name:<9} {loc.xyz[0]:7.3f} {loc.xyz[1]:7.3f} {loc.xyz[2]:7.3f}   {status}")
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
    layout = model.layout
    _echo(
        f"Q-table (paper, N x C^N x Na): {n} x {N_CONTENTS}^{n} x {layout.n_actions} = "
        f"{paper_q_table_size(n):,}"
    )
    _echo(
        f"Q-table (lvibra MDP, locations x C^N x actions): {layout.n_locations} x {N_CONTENTS}^{n} x "
        f"{layout.n_actions} = {layout.q_table_size():,}"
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
    from lvibra.io import write_json
    from lvibra.motion.trajectory import write_trajectory
    from lvibra.motion.build import build_motion_model

    _check_output(output, "-o")
    _check_output(trajectories, "--trajectories", (".json", ".csv"))
    check_distinct({"-o": output, "--trajectories": trajectories}, {"--cell": _cell_file(cell)})
    model = build_motion_model(load_cell(cell, rows, cols), cache=cache)
    write_json(output, model.to_export_dict())
    _status(f"wrote {output}")
    if trajectories is not None:
        trajectory = model.trajectory(model.tour())
        write_trajectory(trajectories, trajectory)
        _status(
            f"wrote {trajectories}: {len(trajectory.t)} samples, {trajectory.duration:.3f} s, "
            f"{len(trajectory.segments)} segments"
        )


paper_app = typer.Typer(help="Reproduce the paper's results.", no_args_is_help=True, context_settings=HELP)
app.add_typer(paper_app, name="paper")


@paper_app.command("table1")
def paper_table1(
    json_output: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    episodes: Annotated[int, typer.Option("--episodes", help="Training episodes.")] = TABLE1_EPISODES,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run.")] = 0,
    shaping: Annotated[
        ShapingName, typer.Option("--shaping", help="table1 (what Table 1 was produced with) or text (the prose).")
    ] = ShapingName.TABLE1,
) -> None:
    """Train per section 6 and print Table 1: learned, exact and the paper's Q-values."""
    from lvibra.learning.paper import PAPER_BEST, reproduce_table1

    result = reproduce_table1(episodes=episodes, seed=seed, shaping=shaping)
    if json_output:
        _echo(dumps_json(result.to_dict()))
        return
    _echo(f"Table 1, two-cell grid, {shaping} shaping, gamma = {result.gamma:g} (inferred from the table)")
    if result.greedy_optimal:
        claim = "under" if result.iterations < 20000 else "NOT under"
        converged = (f"the greedy policy is optimal in every state from iteration {result.iterations} "
                     f"(episode {result.episodes_to_converge}) on: {claim} the paper's 20000")
    else:
        converged = "the final greedy policy is NOT optimal in every state"
    _echo(f"{episodes} episodes, {result.updates} Q-updates; {converged}")
    for name, actions in result.states.items():
        _echo(f"\nstate [{name}], arm over the first cell   learned    exact    paper")
        for action, v in actions.items():
            mark = " <- paper's best" if action == PAPER_BEST[name] else ""
            _echo(f"  {action:<34} {v['learned']:8.3f} {v['exact']:8.3f} {v['paper']:8.2f}{mark}")


@app.command("train")
def train_command(
    output: Annotated[Path, typer.Option("-o", "--output", help="Policy file (.npz) to write.")],
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    reward: Annotated[Reward, typer.Option("--reward", help="time (task time from the motion model) or paper (+-1 shaping).")] = Reward.TIME,
    episodes: Annotated[Optional[int], typer.Option("--episodes", help=f"Training episodes (default: {EPISODES_PER_STATE} per state, at least {MIN_EPISODES}).")] = None,
    envs: Annotated[Optional[int], typer.Option("--envs", help=f"Parallel episodes sharing the Q-table (1: the plain reference loop; default {ENVS}, {LARGE_ENVS} above {LARGE_STATES} states).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of start tables and exploration.")] = 0,
    alpha: Annotated[Optional[float], typer.Option("--alpha", help="Learning rate; 0 is the paper's 1/(1 + visits).")] = None,
    gamma: Annotated[Optional[float], typer.Option("--gamma", help="Discount factor (time: 1.0, paper: 0.9).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the interrupted run from its checkpoint.")] = False,
    curve: Annotated[Optional[Path], typer.Option("--curve", help="Write the learning curve to this PNG.")] = None,
    cache: CacheOption = True,
) -> None:
    """Learn with Q-learning in which order the agents should act; write the policy file."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

    from lvibra.cell.spec import load_cell
    from lvibra.learning.checkpoint import checkpoint_path
    from lvibra.learning.figure import plot_curve
    from lvibra.learning.progress import TrainingProgress
    from lvibra.learning.train import target_for, train_policy
    from lvibra.motion.build import build_motion_model

    _check_output(output, "-o")
    _check_output(curve, "--curve", (".png",))
    check_distinct({"-o": output, "--curve": curve}, {"--cell": _cell_file(cell)})
    spec = load_cell(cell, rows, cols)
    model = build_motion_model(spec, cache=cache)
    target = target_for(spec, model, reward)
    config = target.config(episodes=episodes, envs=envs, seed=seed, alpha=alpha, gamma=gamma)
    bar = Progress(
        TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
        TextColumn("eps {task.fields[eps]:.4f}"), TextColumn("mean {task.fields[mean]}"),
        TimeElapsedColumn(), transient=False, console=Console(stderr=True),
    )
    task: list[TaskID] = []

    def progress(snapshot: TrainingProgress) -> None:
        if not task:  # the run has started (a checkpoint to resume was found, if asked for)
            _status(f"training {config.episodes:,} episodes ({config.envs} in parallel) on {target.mdp.n_states:,} "
                    f"states x {target.mdp.n_actions} actions; checkpoints go to {checkpoint_path(output)}")
            bar.start()
            task.append(bar.add_task("train", total=config.episodes, eps=config.epsilon, mean="-"))
        bar.update(task[0], completed=snapshot.finished, eps=snapshot.epsilon,
                   mean=f"{snapshot.measure} {snapshot.mean_text()}")

    try:
        policy, state = train_policy(target, config, output, resume=resume, progress=progress)
    finally:
        bar.stop()
    summary = TrainingProgress.of(state, config, target.identity.reward)
    _status(f"wrote {output}")
    _echo(f"{output}: {policy.meta.n_states:,} states x {policy.meta.n_actions} actions, "
          f"{state.updates:,} Q-updates; last {summary.recent} episodes: {summary.recent_done:.1%} finished, "
          f"mean {summary.measure} {summary.mean_text()}")
    if curve is not None:
        plot_curve(curve, state, config, target)
        _status(f"wrote {curve}")


TableOption = Annotated[str, typer.Option("--table", help='Start table, rows ";" cells ",": e.g. "PT,T;P,*".')]
ExportOption = Annotated[Optional[Path], typer.Option("--export", help="Write the executed trajectory (.json or .csv).")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON.")]


def _cell_and_table(cell: str, rows: int | None, cols: int | None, table: str, cache: bool):
    """The cell file, the start table on its grid and the motion model."""
    from lvibra.cell.spec import load_cell
    from lvibra.cell.table import TableState
    from lvibra.motion.build import build_motion_model

    spec = load_cell(cell, rows, cols)
    start = TableState.parse(table, spec.grid.rows, spec.grid.cols)
    return spec, start, build_motion_model(spec, cache=cache)


@app.command("plan")
def plan_command(
    table: TableOption,
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    solver: Annotated[Solver, typer.Option("--solver", help="Who plans the task.")] = Solver.EXACT,
    policy: Annotated[Optional[Path], typer.Option("--policy", help="Policy file for --solver policy.")] = None,
    export: ExportOption = None,
    json_output: JsonOption = False,
    cache: CacheOption = True,
) -> None:
    """Plan the task for a start table and print the actions with their real durations."""
    from lvibra.learning.solve import plan_table
    from lvibra.motion.trajectory import write_trajectory

    _check_output(export, "--export", (".json", ".csv"))
    check_distinct({"--export": export}, {"--cell": _cell_file(cell), "--policy": policy})
    spec, start, model = _cell_and_table(cell, rows, cols, table, cache)
    plan = plan_table(spec, model, start, solver, policy)
    if export is not None:
        write_trajectory(export, plan.trajectory(model))
        _status(f"wrote {export}")
    if json_output:
        _echo(dumps_json(plan.to_dict()))
        return
    _echo(f"plan for [{start}] on {spec.name} {spec.grid.rows}x{spec.grid.cols}, solver {solver}, arm starting at home")
    t = 0.0
    for k, step in enumerate(plan.steps, 1):
        t += step.duration_s
        _echo(f"{k:3d}. {step.action:<8} {step.cell:<4} {step.duration_s:7.3f} s   (t = {t:7.3f} s)   table after: {step.table_after}")
    _echo(f"{'done' if plan.done else 'NOT done'}: total {plan.total_s:.3f} s" + (f"; {plan.reason}" if plan.reason else ""))


@app.command("simulate")
def simulate_command(
    table: TableOption,
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    authority: Annotated[Authority, typer.Option("--authority", help="fixed (VIBRA) or dynamic (L-VIBRA).")] = Authority.FIXED,
    policy: Annotated[str, typer.Option("--policy", help="For dynamic authority: greedy, or a policy file from lvibra train.")] = "greedy",
    humans: Annotated[Optional[float], typer.Option("--humans", help="People per minute (default: the cell file's humans.rate_per_min).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the people's arrivals, cells and deeds.")] = 0,
    time_limit: Annotated[float, typer.Option("--time-limit", help="Stop after this many simulated seconds.")] = TIME_LIMIT_S,
    timeline: Annotated[Optional[Path], typer.Option("--timeline", help="Write the timeline JSON.")] = None,
    gantt: Annotated[Optional[Path], typer.Option("--gantt", help="Write the Gantt chart PNG.")] = None,
    export: ExportOption = None,
    json_output: JsonOption = False,
    cache: CacheOption = True,
) -> None:
    """Run the agent society on a start table in the simulated cell, people coming in."""
    from lvibra.learning.solve import GREEDY, controller_for
    from lvibra.motion.trajectory import write_trajectory
    from lvibra.sim.simulator import CellSimulator, check_run

    _check_output(export, "--export", (".json", ".csv"))
    _check_output(timeline, "--timeline", (".json",))
    _check_output(gantt, "--gantt", (".png",))
    check_distinct({"--export": export, "--timeline": timeline, "--gantt": gantt},
                   {"--cell": _cell_file(cell), "--policy": None if policy == "greedy" else Path(policy)})
    # --policy greedy is the default under either authority; any other value asks for dynamic.
    chosen = policy if authority is Authority.DYNAMIC or policy != GREEDY else None
    check_run(authority, chosen, humans, time_limit, seed)
    spec, start, model = _cell_and_table(cell, rows, cols, table, cache)
    controller = None if chosen is None else controller_for(spec, model, chosen)
    result = CellSimulator(spec, model).run(start, authority, controller, humans, seed, time_limit)
    if timeline is not None:
        result.timeline.write_json(timeline)
        _status(f"wrote {timeline}")
    if gantt is not None:
        result.timeline.write_gantt(gantt, f"{spec.name} {spec.grid.rows}x{spec.grid.cols} [{start}], {authority} authority, seed {seed}")
        _status(f"wrote {gantt}")
    if export is not None:
        write_trajectory(export, result.trajectory())
        _status(f"wrote {export}")
    if json_output:
        _echo(dumps_json(result.to_json()))
        return
    rate = spec.humans.rate_per_min if humans is None else humans
    _echo(f"simulated [{start}] on {spec.name} {spec.grid.rows}x{spec.grid.cols}, {authority} authority, "
          f"{rate:g} people per minute, seed {seed}")
    for k, a in enumerate(result.actions, 1):
        _echo(f"{k:3d}. {a['agent']:<9} {a['action']:<13} {a['cell']:<4} {a['t0']:8.3f} -> {a['t1']:8.3f} s")
    s = result.separation
    _echo(f"{'done' if result.done else 'NOT done'} ({result.reason}) at {result.total_s:.3f} s: "
          f"{_count(result.packed, 'piece')} packed, table [{result.table}]; "
          f"{_count(result.human_events, 'person', 'people')} came in, {_count(result.preemptions, 'preemption')}")
    if s.distance is not None:
        _echo(f"closest a person came to the arm in motion: {s.distance:.3f} m (S_p there {s.protective:.3f} m)")


def _warn(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    typer.echo(f"lvibra: warning: {message}", err=True)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit: 0 on success, 2 on a usage or input error, 130 on Ctrl-C."""
    import warnings

    from typer._click.exceptions import ClickException

    warnings.showwarning = _warn  # one line on stderr, as every other message
    try:
        code = app(args=argv, prog_name="lvibra", standalone_mode=False)
    except ClickException as exc:  # usage errors: a bad option, a missing one, a bad choice
        message = exc.format_message().replace("Value error, ", "")
        if message:
            typer.echo(f"lvibra: error: {message}", err=True)
        sys.exit(exc.exit_code)
    except TrainingInterrupted as exc:
        typer.echo(
            f"lvibra: stopped: interrupted after {exc.started} of {exc.episodes} episodes; checkpoint "
            f"saved to {exc.checkpoint}; run the same command with --resume to continue",
            err=True,
        )
        sys.exit(130)
    except ParameterError as exc:
        flag = FLAGS.get(exc.parameter, exc.parameter)
        typer.echo(f"lvibra: error: {flag} {exc.detail.removeprefix('= ')}", err=True)
        sys.exit(2)
    except LvibraError as exc:
        typer.echo(f"lvibra: error: {exc}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("lvibra: interrupted", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
