"""``lvibra sweep``: the learners over a grid of settings, on Ray Tune, a pool or here."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from lvibra.cli.app import CacheOption, JsonOption, app, echo, status
from lvibra.cli.scale import AddressOption, BackendOption, WorkersOption, runner_of
from lvibra.errors import LvibraError, ParameterError
from lvibra.io import dumps_json

SWEEP_FLAGS = {
    "cells": "--cells", "sizes": "--sizes", "learners": "--learners", "seeds": "--seeds", "episodes": "--episodes",
    "steps": "--steps", "alpha": "--alpha",
    "gamma": "--gamma", "envs": "--envs", "tables": "--tables", "backend": "--backend", "workers": "--workers",
    "address": "--address", "seed": "--seeds",
}
"""The sweep's parameter names as its flags spell them (for ParameterError messages)."""


@app.command("sweep")
def sweep_command(
    output: Annotated[Path, typer.Option("-o", "--output", help="The sweep's folder (made if missing; a sweep there resumes).")],
    config: Annotated[Path | None, typer.Argument(help="Sweep file (TOML with a \\[sweep] table); flags override it.")] = None,
    cells: Annotated[str | None, typer.Option("--cells", help="Cells, e.g. panda,ur5 (default panda).")] = None,
    sizes: Annotated[str | None, typer.Option("--sizes", help="Grid sizes, e.g. 2x2,3x3 (default 2x2).")] = None,
    learners: Annotated[str | None, typer.Option("--learners", help="Who learns, e.g. tabular,neural: tabular (the one-arm Q-table, the default), neural (one arm or several), central and independent (several arms); each cell is trained by those of its kind.")] = None,
    seeds: Annotated[str | None, typer.Option("--seeds", help="Seeds, e.g. 0,1,2 or 0-4 (default 0).")] = None,
    episodes: Annotated[str | None, typer.Option("--episodes", help="Training episodes of the tabular learners, e.g. 20000,40000 (default: 20 per state, at least 50 000; several arms: 50 000).")] = None,
    steps: Annotated[str | None, typer.Option("--steps", help="Training steps (several arms: decisions) of the neural learner, e.g. 200000,400000 (default 1 000 000).")] = None,
    alpha: Annotated[str | None, typer.Option("--alpha", help="Learning rates, e.g. 0,1 (0: the paper's 1/(1 + visits); default 1).")] = None,
    gamma: Annotated[str | None, typer.Option("--gamma", help="Discount factors (default 1).")] = None,
    envs: Annotated[str | None, typer.Option("--envs", help="Parallel episodes (default 256, 4096 above 100 000 states).")] = None,
    tables: Annotated[str | None, typer.Option("--tables", help="Evaluation tables per run: a count or all (default 200).")] = None,
    backend: BackendOption = "auto",
    workers: WorkersOption = None,
    address: AddressOption = None,
    json_output: JsonOption = False,
    cache: CacheOption = True,
) -> None:
    """Train the learners for every combination of the settings, evaluate each policy against
    the optimum (one arm: the closed form; several arms: the exact makespan), and write
    DIR/policies, DIR/runs and DIR/results.csv."""
    from lvibra.scale.sweep import check_cells, run_sweep

    if output.exists() and not output.is_dir():
        raise LvibraError(f"-o {output} is a file; give the sweep's folder")
    try:
        spec = _spec(config, cells, sizes, seeds, episodes, alpha, gamma, envs, tables, learners, steps)
        runner = runner_of(backend, workers, address)
    except ParameterError as exc:
        raise LvibraError(f"{SWEEP_FLAGS.get(exc.parameter, exc.parameter)} {exc.detail.removeprefix('= ')}") from None
    check_cells(spec)
    bar = _Bar()
    try:
        rows = run_sweep(spec, output, runner, progress=bar.progress(runner.describe()), cache=cache)
    finally:
        bar.stop()
    status(f"wrote {output / 'results.csv'}")
    if json_output:
        echo(dumps_json(rows))
    else:
        _print_table(rows)


def _spec(config: Path | None, cells: str | None, sizes: str | None, seeds: str | None, episodes: str | None,
          alpha: str | None, gamma: str | None, envs: str | None, tables: str | None, learners: str | None = None,
          steps: str | None = None) -> Any:
    """The sweep file's spec (or the defaults), with the flags given in place of its values."""
    from lvibra.scale.sweep import SweepSpec
    from lvibra.scale.sweep_file import (
        load_sweep,
        parse_cells,
        parse_floats,
        parse_ints,
        parse_sizes,
    )

    spec = load_sweep(config) if config is not None else SweepSpec()
    return spec.override(
        cells=parse_cells(cells) if cells is not None else None,
        sizes=parse_sizes(sizes) if sizes is not None else None,
        learners=parse_cells(learners) if learners is not None else None,
        steps=parse_ints(steps, "steps") if steps is not None else None,
        seeds=parse_ints(seeds, "seeds") if seeds is not None else None,
        episodes=parse_ints(episodes, "episodes") if episodes is not None else None,
        alpha=parse_floats(alpha, "alpha") if alpha is not None else None,
        gamma=parse_floats(gamma, "gamma") if gamma is not None else None,
        envs=parse_ints(envs, "envs") if envs is not None else None,
        tables=tables,
    )


class _Bar:
    """The progress bar on stderr (runs done of all), started with the status line."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
                            TimeElapsedColumn(), console=Console(stderr=True))
        self.task: Any = None

    def progress(self, where: str) -> Any:
        """The ``progress(done, total)`` of :func:`lvibra.scale.sweep.run_sweep`."""

        def update(done: int, total: int) -> None:
            if self.task is None:
                status(f"sweeping {total} runs ({done} already done) on {where}")
                self.bar.start()
                self.task = self.bar.add_task("sweep", total=total)
            self.bar.update(self.task, completed=done)

        return update

    def stop(self) -> None:
        """Stop the bar (it stays on screen)."""
        self.bar.stop()


def _print_table(rows: list[dict[str, Any]]) -> None:
    """The results, one line per run: finished share, learned / optimum, share optimal, updates
    (the one-arm Q-table's), wall time."""
    width = max([len("run")] + [len(row["run"]) for row in rows])
    echo(f"{'run':<{width}}  finished  mean/opt  worst/opt  optimal  Q-updates  wall [s]")
    for row in rows:
        mean = "-" if row["ratio_mean"] is None else f"{row['ratio_mean']:.4f}"
        worst = "-" if row["ratio_worst"] is None else f"{row['ratio_worst']:.4f}"
        echo(f"{row['run']:<{width}}  {row['finished']:8.1%}  {mean:>8}  {worst:>9}  {row['optimal_share']:7.1%}  "
             f"{'-' if row['q_updates'] is None else format(row['q_updates'], ','):>9}  {row['wall_s']:8.2f}")
