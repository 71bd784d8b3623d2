"""``lvibra replay``, and the ``--html`` replay of ``plan`` and ``simulate``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from lvibra.cli.app import ColsOption, RowsOption, app, check_output, status
from lvibra.io import check_distinct

if TYPE_CHECKING:
    from lvibra.viz.replay import Replay


def write_html(path: Path, replay: Replay) -> None:
    """Write the replay page and say so."""
    from lvibra.viz.html import write_replay_html

    write_replay_html(path, replay)
    status(f"wrote {path}")


@app.command("replay")
def replay_command(
    source: Annotated[Path, typer.Argument(help="A timeline JSON (simulate --timeline) or a trajectory "
                                                "(plan/simulate --export: .json, .csv or .mcap).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="The replay page to write (.html).")],
    cell: Annotated[str | None, typer.Option(
        "--cell", help="The cell the file was made on (default: the one a timeline names, else panda).")] = None,
    rows: RowsOption = None,
    cols: ColsOption = None,
    table: Annotated[str | None, typer.Option(
        "--table", help='Start table of a trajectory file, e.g. "PT,T;P,*" (a timeline knows its own).')] = None,
    start: Annotated[float, typer.Option("--start", help="Replay from this time of the run \\[s].")] = 0.0,
    end: Annotated[float | None, typer.Option("--end", help="Replay up to this time of the run \\[s] (default: its end).")] = None,
) -> None:
    """Write the 3D replay of a run or a plan from the file it wrote: one HTML page with the
    robot, the table and its parts, the people, and what every agent does over time."""
    from lvibra.viz.replay import read_replay

    check_output(output, "--output", (".html",))
    check_distinct({"--output": output}, {"SOURCE": source})
    replay = read_replay(source, cell, rows, cols, table)
    write_html(output, replay if start == 0 and end is None else replay.clip(start, end))
