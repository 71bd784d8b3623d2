"""The CLI's application: the typer apps, the options every command shares, and how it prints.

Results go to stdout, progress and status ("wrote ...") to stderr. Defaults and validation come
from the library; the CLI only maps the library's parameter names to its flags (:data:`FLAGS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from lvibra._version import __version__
from lvibra.cell.spec import CellSpec, names_shipped_cell
from lvibra.errors import LvibraError
from lvibra.io import check_writable
from lvibra.motion.trajectory import Trajectory


@dataclass(frozen=True)
class Outputs:
    """What a ``plan`` or ``simulate`` writes besides its summary (each already checked)."""

    export: Path | None = None
    tool_path: bool = False
    html: Path | None = None
    json: bool = False
    timeline: Path | None = None
    gantt: Path | None = None


@dataclass(frozen=True)
class SimulateRun:
    """What a ``simulate`` runs: the start table, who decides, the people, the limit."""

    table: str
    authority: str
    policy: str
    humans: float | None
    seed: int
    time_limit: float
    safety: str | None = None
    """The safety mode in force (None: the cell file's)."""


@dataclass(frozen=True)
class TrainRun:
    """What a ``train`` asks for: each option as given (None where it was not: the library holds
    the defaults) and the flags that were given."""

    output: Path
    cell: str
    reward: str
    learner: str | None
    episodes: int | None
    envs: int | None
    seed: int
    alpha: float | None
    gamma: float | None
    sizes: tuple[tuple[int, int], ...]
    """The grid sizes of --sizes, parsed (none without it)."""
    steps: int | None
    updates: int | None
    net: str | None
    resume: bool
    curve: Path | None
    cache: bool
    given: frozenset[str]
    """The flags given (``"--steps"``, ...)."""
    humans: float | None = None
    """People per minute to train with in the simulator (None: the cell MDP, no people)."""
    safety: str | None = None
    """The safety mode to train under (None: the cell file's)."""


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
    "resume": "--resume", "seed": "--seed", "sizes": "--sizes", "steps": "--steps", "architecture": "--net", "updates": "--updates",
    "tables": "--tables", "chunk": "--chunk", "backend": "--backend", "workers": "--workers", "address": "--address",
    "safety": "--safety", "search": "--search",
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
    str, typer.Option("--cell", help="Shipped cell name (panda, ur5, xarm7; lvibra robots lists them) or path to a cell .toml.")
]
RowsOption = Annotated[int | None, typer.Option("--rows", help="Grid rows (overrides the file).")]
ColsOption = Annotated[int | None, typer.Option("--cols", help="Grid columns (overrides the file).")]
CacheOption = Annotated[
    bool, typer.Option("--cache/--no-cache", help="Use the on-disk motion-model cache.")
]


def echo(text: str = "") -> None:
    """A result line (stdout)."""
    typer.echo(text)


def status(text: str) -> None:
    """A status line (stderr), so piped results stay clean."""
    typer.echo(text, err=True)


def check_output(path: Path | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """Fail before any work when ``path`` could not be written: wrong suffix, no such folder."""
    if path is None:
        return
    if suffixes and path.suffix.lower() not in suffixes:
        raise LvibraError(f"{option} {path}: use a {' or '.join(suffixes)} name")
    check_writable(path)


def check_tool_path(tool_path: bool, export: Path | None) -> None:
    """--tool-path only adds to an --export."""
    if tool_path and export is None:
        raise LvibraError("--tool-path adds the tool's poses to the exported trajectory; give --export FILE too")


def cell_file(cell: str) -> Path | None:
    """The file --cell names, when it is a path (a shipped cell's name is not)."""
    return None if names_shipped_cell(cell) else Path(cell)


def count(n: int, one: str, many: str = "") -> str:
    return f"{n} {one if n == 1 else many or one + 's'}"


paper_app = typer.Typer(help="Reproduce the paper's results.", no_args_is_help=True, context_settings=HELP)
app.add_typer(paper_app, name="paper")


TableOption = Annotated[str, typer.Option("--table", help='Start table, rows ";" cells ",": e.g. "PT,T;P,*".')]
ExportOption = Annotated[Path | None, typer.Option(
    "--export", help="Write the executed trajectory (.json, .csv, or .mcap: ROS 2 messages).")]
ToolPathOption = Annotated[bool, typer.Option(
    "--tool-path", help="Add the tool frame's pose (world frame) at every sample to --export.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON.")]
SafetyOption = Annotated[str | None, typer.Option(
    "--safety", help="The safety mode, over the cell file's \\[safety] mode: stop (stop and hold while a person is in "
    "the cell), ssm (speed and separation monitoring) or pfl (ssm for the head and the neck, power and force limiting "
    "for the other body parts).")]
HtmlOption = Annotated[Path | None, typer.Option(
    "--html", help="Write the 3D replay: one HTML page that plays offline in a browser.")]


def export_trajectory(path: Path, trajectory: Trajectory, spec: CellSpec, tool_path: bool) -> None:
    """Write --export (with the tool's poses for --tool-path)."""
    from lvibra.motion.trajectory import with_tool_path, write_trajectory

    if tool_path:
        from lvibra.kinematics.robot import Robot

        trajectory = with_tool_path(trajectory, Robot(spec))
    write_trajectory(path, trajectory)
    status(f"wrote {path}")
