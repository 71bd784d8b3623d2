"""``lvibra train --learner neural`` on a one-arm cell (cells of several arms: :mod:`lvibra.cli.team`)."""

from __future__ import annotations

from lvibra.cell.spec import CellSpec
from lvibra.cli.app import TrainRun, echo, status


def train_neural_command(run: TrainRun, spec: CellSpec) -> None:
    """Train the compact learner on the grid sizes of ``run`` (``--sizes``, or the grid of
    ``spec``) on the one-arm cell ``spec``, write the policy file and, with ``--curve``, the
    learning-curve picture (the output paths checked already, the flags refused that it does
    not take)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from lvibra.learning.neural.dqn import NeuralConfig, NeuralProgress
    from lvibra.learning.neural.neural_figure import plot_neural_curve
    from lvibra.learning.neural.neural_policy import size_name
    from lvibra.learning.neural.neural_train import (
        EVAL_TABLES,
        neural_target,
        train_neural,
    )
    from lvibra.learning.tabular.checkpoint import checkpoint_path, output_lock
    from lvibra.motion.build import build_motion_model

    output, curve = run.output, run.curve
    grid = run.sizes or ((spec.grid.rows, spec.grid.cols),)
    for rows, cols in grid:
        spec.with_grid(rows, cols)  # a grid that does not fit the table fails here, before any build
    given = {"steps": run.steps, "updates": run.updates, "architecture": run.net}
    config = NeuralConfig(seed=run.seed, **{k: v for k, v in given.items() if v is not None})  # type: ignore[arg-type]
    with output_lock(output):
        target = neural_target(spec, grid, lambda s: build_motion_model(s, cache=run.cache), config.architecture)
        status(f"training the neural learner ({config.architecture.value} network) on {spec.name} "
               f"{', '.join(target.sizes)} for {config.chunks * config.chunk * config.envs:,} steps "
               f"({config.envs} episodes at once); checkpoints go to {checkpoint_path(output)}")
        bar = Progress(TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"),
                       TextColumn("{task.fields[ratio]}"), TimeElapsedColumn(), console=Console(stderr=True))
        with bar:
            task = bar.add_task("train", total=config.chunks * config.chunk * config.envs, ratio="")

            def progress(p: NeuralProgress) -> None:
                ratio = " ".join(f"{size} {v:.4f}" for size, v in p.mean.items())
                bar.update(task, completed=p.steps, ratio=f"time/optimum {ratio}" if ratio else "")

            policy = train_neural(target, config, output, resume=run.resume, progress=progress)
    status(f"wrote {output}")
    last = {size: (policy.curve["mean"][-1][k], policy.curve["worst"][-1][k], policy.curve["finished"][-1][k])
            for k, size in enumerate(policy.sizes)}
    figures = "; ".join(f"{size}: mean {m:.4f}, worst {w:.4f}, {f:.0%} finished" for size, (m, w, f) in last.items())
    echo(f"{output}: neural learner ({policy.architecture.value}), {policy.n_parameters:,} parameters, "
         f"{size_name(*grid[0]) if len(grid) == 1 else 'sizes ' + ','.join(policy.sizes)}; greedy task time over the "
         f"optimum on {EVAL_TABLES} held-out tables per size: {figures}")
    if curve is not None:
        plot_neural_curve(curve, policy)
        status(f"wrote {curve}")
