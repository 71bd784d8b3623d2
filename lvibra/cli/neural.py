"""``lvibra train --learner neural`` on a one-arm cell (two-arm cells: :mod:`lvibra.cli.team`)."""

from __future__ import annotations

from pathlib import Path

from lvibra.cli.app import echo, status
from lvibra.errors import LvibraError


def train_neural_command(output: Path, cell: str, sizes: str | None, run: tuple[int | None, int | None],
                         net: str | None, seed: int, resume: bool, curve: Path | None, cache: bool,
                         single_arm_tabular: list[str]) -> None:
    """Train the compact learner on ``sizes`` of ``cell`` (its output paths checked already),
    write the policy file and, with ``curve``, the learning-curve picture. ``run``: --steps and
    --updates (None: the defaults)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from lvibra.cell.spec import load_cell
    from lvibra.learning.neural.dqn import NeuralConfig, NeuralProgress
    from lvibra.learning.neural.neural_figure import plot_neural_curve
    from lvibra.learning.neural.neural_policy import size_name
    from lvibra.learning.neural.neural_train import (
        EVAL_TABLES,
        neural_target,
        parse_sizes,
        train_neural,
    )
    from lvibra.learning.tabular.checkpoint import checkpoint_path, output_lock
    from lvibra.motion.build import build_motion_model

    if single_arm_tabular:
        raise LvibraError(f"{single_arm_tabular[0]} is an option of the tabular learner; --learner neural takes "
                          "--sizes, --steps, --updates, --net, --seed, --resume and --curve")
    spec = load_cell(cell)
    grid = parse_sizes(sizes) if sizes else ((spec.grid.rows, spec.grid.cols),)
    for rows, cols in grid:
        spec.with_grid(rows, cols)  # a grid that does not fit the table fails here, before any build
    steps, updates = run
    options: dict[str, object] = {"seed": seed}
    if steps is not None:
        options["steps"] = steps
    if updates is not None:
        options["updates"] = updates
    if net is not None:
        options["architecture"] = net
    config = NeuralConfig(**options)  # type: ignore[arg-type]
    with output_lock(output):
        target = neural_target(spec, grid, lambda s: build_motion_model(s, cache=cache), config.architecture)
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

            policy = train_neural(target, config, output, resume=resume, progress=progress)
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
