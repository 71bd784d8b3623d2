"""What ``lvibra plan`` and ``lvibra simulate`` export (any cell), and what ``lvibra train``
does on a cell of several arms."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lvibra.cli.app import TrainRun, echo, export_trajectory, status
from lvibra.errors import LvibraError
from lvibra.learning.team_learner import LearnerKind

if TYPE_CHECKING:
    from lvibra.cell.shared import SharedCellSpec
    from lvibra.cell.spec import CellSpec
    from lvibra.motion.trajectory import Trajectory
    from lvibra.task.game import Team


TEAM_FORMATS = (".json", ".mcap")
"""The --export names of a two-arm cell: its JSON, or MCAP with each arm's topics."""


def check_team_export(export: Path | None) -> None:
    """A two-arm --export is JSON or MCAP."""
    if export is not None and export.suffix.lower() not in TEAM_FORMATS:
        raise LvibraError(f"--export {export}: a trajectory of several arms is written as JSON or MCAP; use a .json or "
                          ".mcap name")


def export_team(path: Path, spec: SharedCellSpec, team: Team, paths: tuple[Trajectory, ...],
                tool_path: bool) -> None:
    """Write a two-arm --export: the JSON of :func:`paths_dict`, or MCAP with each arm's
    topics under ``/<arm>``; with the tool's poses for --tool-path."""
    from lvibra.io import write_json
    from lvibra.motion.trajectory import with_tool_path, write_trajectories
    from lvibra.task.play import paths_dict

    if tool_path:
        from lvibra.kinematics.robot import Robot

        paths = tuple(with_tool_path(p, Robot(c)) for p, c in zip(paths, spec.arm_cells, strict=True))
    if path.suffix.lower() == ".mcap":
        write_trajectories(path, dict(zip(team.names, paths, strict=True)))
    else:
        write_json(path, paths_dict(team, paths))
    status(f"wrote {path}")


def export_paths(path: Path, spec: CellSpec | SharedCellSpec, team: Team | None, paths: tuple[Trajectory, ...],
                 tool_path: bool) -> None:
    """--export of any cell: the one arm's trajectory file, or the JSON or MCAP of several arms
    (each arm's ``paths`` on one time base; ``team``: their game)."""
    from lvibra.cell.shared import SharedCellSpec

    if isinstance(spec, SharedCellSpec):
        assert team is not None
        export_team(path, spec, team, paths, tool_path)
    else:
        export_trajectory(path, paths[0], spec, tool_path)


EVALUATED = 100
"""Seeded random tables the end of a run of several arms plays on grids too large to play them all."""


def train_team_command(run: TrainRun, spec: SharedCellSpec) -> None:
    """``lvibra train`` on the cell of several arms ``spec`` (the output paths checked already,
    the flags refused that it does not take): train a learner, write its policy file, and print
    how its greedy play does on every table with a piece. A neural run checkpoints next to the
    output and continues from there with ``--resume``."""
    import numpy as np
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from lvibra.cell.table import TableState
    from lvibra.learning.tabular.checkpoint import checkpoint_path, output_lock, require_checkpoint
    from lvibra.learning.team_learn import save_team_policy, train
    from lvibra.learning.team_learner import TeamConfig, check_grid, piece_tables
    from lvibra.task.build import build_team
    from lvibra.task.play import run as play

    output, seed, resume = run.output, run.seed, run.resume
    kind = LearnerKind(run.learner or LearnerKind.CENTRAL)
    if len(run.sizes) > 1:
        raise LvibraError(f"--sizes {','.join(f'{r}x{c}' for r, c in run.sizes)}: the learner of several arms learns one "
                          "grid size; give one")
    neural = kind is LearnerKind.NEURAL
    count = "decisions" if neural else "episodes"
    length = run.steps if neural else run.episodes
    if length is None and neural:  # the learner's own default length
        from lvibra.learning.neural.dqn import NeuralConfig

        length = NeuralConfig().steps
    config = TeamConfig(TeamConfig().episodes if length is None else length, seed=seed)
    if not neural:
        check_grid(spec.grid.rows, spec.grid.cols)  # before the team is built
    with output_lock(output):  # a second run on -o stops here, before any work
        ckpt = checkpoint_path(output) if neural else None
        if resume and ckpt is not None:  # before the team is built (a tabular --resume is refused above)
            require_checkpoint(ckpt)
        team = build_team(spec, cache=run.cache)
        status(f"training the {kind} learner of {spec.name} {spec.grid.rows}x{spec.grid.cols} for "
               f"{config.episodes:,} {count}" + (" (resumed from its checkpoint)" if resume else ""))
        bar = Progress(TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn(count),
                       TimeElapsedColumn(), console=Console(stderr=True))
        with bar:
            task = bar.add_task("train", total=config.episodes)
            trained = train(team, kind, config, lambda done: bar.update(task, completed=done), ckpt, resume)
        save_team_policy(output, trained, spec, team, config)
        if ckpt is not None:
            ckpt.unlink(missing_ok=True)
    status(f"wrote {output}")
    rng = np.random.default_rng(0)
    tables = piece_tables(spec.grid.rows, spec.grid.cols) if spec.n_cells <= 4 else \
        [TableState.random(spec.grid.rows, spec.grid.cols, rng) for _ in range(EVALUATED)]
    plans = [play(team, t, trained, "policy") for t in tables]
    finished = [p.total_s for p in plans if p.done]
    mean = f"mean makespan {sum(finished) / len(finished):.3f} s" if finished else "none finished"
    which = "tables with a piece" if spec.n_cells <= 4 else "seeded random tables with a piece"
    values = "parameters" if neural else "Q-values"
    echo(f"{output}: {kind} learner, {trained.n_values:,} {values}, {config.episodes:,} {count} (seed {seed}); "
         f"greedy play finishes {len(finished)} of {len(plans)} {which}, {mean}")
