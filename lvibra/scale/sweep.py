"""A sweep: learners trained over a grid of settings, each run evaluated against the optimum
(one arm: the closed form; several arms: the exact makespan), on Ray Tune, a process pool or
this process.

The one-arm Q-table's grid is cells x sizes x episodes x alpha x gamma x envs x seeds; the
other learners' (:mod:`lvibra.scale.sweep_learners`) cells x sizes x their length x seeds
(:class:`SweepSpec`, read
from the ``[sweep]`` table of a TOML file by :func:`lvibra.scale.sweep_file.load_sweep`). Each run has an id made of its
settings (``panda-2x2-e20000-a1-g1-n64-s0``) and writes, in the sweep's folder ``DIR``:

- ``DIR/policies/<id>.npz``: its policy (:func:`lvibra.learning.tabular.train.train_policy`, which
  checkpoints next to it, so a run whose worker died resumes where it was, to the same policy);
- ``DIR/runs/<id>.json``: its result row, written atomically and last.

A run whose row is there, names the run's settings and matches its policy file's sha256 is
done: :func:`run_sweep` skips it, so an interrupted sweep resumes. Once every run is done it
writes ``DIR/results.csv`` (one line per run, in the spec's order). Every field of a row but
``wall_s`` is the same bit for bit whoever runs it: training is seeded, the evaluation tables are
drawn once (:func:`lvibra.scale.tables.evaluation_tables`) and the evaluation is exact.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import LvibraError, OutputError, ParameterError, PolicyFileError
from lvibra.io import atomic_write_text, rounded, write_json
from lvibra.learning.tabular.config import QConfig, default_envs, default_episodes
from lvibra.learning.team_learner import DEFAULT_EPISODES as TEAM_EPISODES
from lvibra.scale.runner import Backend, Runner
from lvibra.scale.sweep_learners import (
    LEARNERS,
    NEURAL,
    ONE_ARM,
    SEVERAL_ARMS,
    TABULAR,
    check_learner,
    figures_of,
    run_learner,
    sha256_of,
)
from lvibra.scale.tables import parse_tables

TABLES = 200
"""Evaluation tables per run when none are asked for."""
MAX_SIDE = 8
"""Most rows or columns of a size (the tabular learner fits only small grids anyway)."""
MAX_RUNS = 10_000
"""The most runs one sweep has."""
COLUMNS = (
    "run", "cell", "rows", "cols", "seed", "episodes", "alpha", "gamma", "envs", "policy", "policy_sha256",
    "tables", "table_seed", "finished", "learned_mean_s", "optimum_mean_s", "ratio_mean", "ratio_worst",
    "optimal_share", "q_updates", "wall_s", "learner", "steps",
)
"""The fields of a result row, in the order of ``results.csv``."""
KEYS = ("cells", "sizes", "learners", "seeds", "episodes", "steps", "alpha", "gamma", "envs", "tables", "table_seed")
"""The keys of a sweep file's ``[sweep]`` table."""



@dataclass(frozen=True)
class Run:
    """One run of a sweep: a cell, a grid size and the learner's settings."""

    cell: str
    """A shipped cell's name or a cell file's path."""
    rows: int
    cols: int
    seed: int
    episodes: int
    alpha: float
    gamma: float
    envs: int
    learner: str = TABULAR
    """Who learns (:data:`LEARNERS`); the tabular learner's settings are the fields above, the
    others' their length (``episodes``, or ``steps`` for the neural learner) and seed."""
    steps: int = 0
    """The neural learner's training steps (one arm) or decisions (several arms)."""

    @property
    def id(self) -> str:
        """The run's name, from its settings (file-name safe): ``panda-2x2-e20000-a1-g1-n64-s0``
        (the one-arm tabular learner), ``panda2-2x2-central-e50000-s0``, ``panda-3x3-neural-t400000-s0``."""
        head = f"{cell_label(self.cell)}-{self.rows}x{self.cols}"
        if self.learner == TABULAR:
            return f"{head}-e{self.episodes}-a{_number(self.alpha)}-g{_number(self.gamma)}-n{self.envs}-s{self.seed}"
        length = f"t{self.steps}" if self.learner == NEURAL else f"e{self.episodes}"
        return f"{head}-{self.learner}-{length}-s{self.seed}"

    def config(self, **overrides: Any) -> QConfig:
        """The Q-learning options of this run: the time reward's, with its settings."""
        from lvibra.learning.tabular.config import config_for

        return config_for("time", episodes=self.episodes, alpha=self.alpha, gamma=self.gamma, envs=self.envs,
                          seed=self.seed, **overrides)


def cell_label(cell: str) -> str:
    """The part of a run id naming ``cell``: its name, or a cell file's stem, made file-name safe."""
    name = Path(cell).stem if cell.lower().endswith(".toml") else cell
    return re.sub(r"[^A-Za-z0-9_.]+", "_", name).strip("._") or "cell"


def _number(value: float) -> str:
    """The shortest text that reads back as ``value`` (``1.0`` -> ``1``), so ids never collide."""
    return repr(float(value)).removesuffix(".0")


@dataclass(frozen=True)
class SweepSpec:
    """The grid of a sweep. Every field but ``tables`` and ``table_seed`` is a tuple of values;
    the runs are every combination (:meth:`runs`)."""

    cells: tuple[str, ...] = ("panda",)
    """Shipped cell names or cell file paths."""
    sizes: tuple[tuple[int, int], ...] = ((2, 2),)
    """Grid sizes (rows, cols)."""
    learners: tuple[str, ...] = (TABULAR,)
    """Who learns (:data:`LEARNERS`): each cell's runs are of those of its kind (one arm or several)."""
    seeds: tuple[int, ...] = (0,)
    episodes: tuple[int, ...] = ()
    """Training episodes; empty: the recommended count of each size (20 per state, at least 50 000)
    for the one-arm Q-table, 50 000 for the tabular learners of several arms."""
    steps: tuple[int, ...] = ()
    """The neural learner's training length; empty: its default (1 000 000 steps or decisions)."""
    alpha: tuple[float, ...] = (1.0,)
    """Learning rates (0: the paper's 1/(1 + visits))."""
    gamma: tuple[float, ...] = (1.0,)
    """Discount factors."""
    envs: tuple[int, ...] = ()
    """Parallel episodes; empty: the recommended count of each size."""
    tables: int | str = TABLES
    """Evaluation tables per run: a count, or ``all`` (every table with a piece)."""
    table_seed: int = 0
    """Seed of the evaluation tables' draw."""

    def __post_init__(self) -> None:
        for name in ("cells", "sizes", "learners", "seeds", "episodes", "steps", "alpha", "gamma", "envs"):
            values = getattr(self, name)
            if not isinstance(values, tuple):
                raise ParameterError(name, f"must be a tuple of values, not {type(values).__name__}")
            if name not in ("episodes", "steps", "envs") and not values:
                raise ParameterError(name, "is empty; give at least one value")
            if len(set(values)) != len(values):
                raise ParameterError(name, f"= {_text(values)} names a value twice")
        for cell in self.cells:
            if not isinstance(cell, str) or not cell.strip():
                raise ParameterError("cells", f"must be cell names or cell files, not {cell!r}")
        for learner in self.learners:
            if learner not in LEARNERS:
                raise ParameterError("learners", f"= {learner!r} is not a learner; the sweep trains {', '.join(LEARNERS)}")
        for rows, cols in self.sizes:
            _check_size(rows, cols, TABULAR in self.learners)
        for value in self.steps:
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 10**9:
                raise ParameterError("steps", f"must be whole numbers in [1, 10^9], not {value!r}")
        for name, kind in (("seeds", "seed"), ("episodes", "episodes"), ("envs", "envs")):
            for value in getattr(self, name):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ParameterError(name, f"must be whole numbers, not {value!r}")
                _check_option(name, **{kind: value})
        for name in ("alpha", "gamma"):
            for value in getattr(self, name):
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ParameterError(name, f"must be numbers, not {value!r}")
                _check_option(name, **{name: float(value)})
        object.__setattr__(self, "alpha", tuple(float(a) for a in self.alpha))
        object.__setattr__(self, "gamma", tuple(float(g) for g in self.gamma))
        object.__setattr__(self, "tables", parse_tables(self.tables))
        if isinstance(self.table_seed, bool) or not isinstance(self.table_seed, int) or self.table_seed < 0:
            raise ParameterError("table_seed", f"must be a whole number >= 0, not {self.table_seed!r}")
        count = len(self.cells) * len(self.sizes) * len(self.seeds) * len(self.learners) * len(self.alpha) \
            * len(self.gamma) * max(1, len(self.episodes)) * max(1, len(self.steps)) * max(1, len(self.envs))
        if count > MAX_RUNS:
            raise ParameterError("seeds", f"and the other lists make {count:,} runs; a sweep has at most {MAX_RUNS:,}")
        # A cell file is read where each run runs (a Ray Tune trial runs in a folder of its own).
        from lvibra.cell.spec import names_shipped_cell

        object.__setattr__(self, "cells", tuple(c if names_shipped_cell(c) else str(Path(c).absolute())
                                                for c in self.cells))
        ids = [run.id for run in self.runs()]
        if len(set(ids)) != len(ids):
            raise ParameterError("cells", f"= {_text(self.cells)}: two cells give runs the same id; give the cell "
                                 "files different names")

    def runs(self) -> tuple[Run, ...]:
        """Every run of the grid, in a fixed order: cell, size, learner, then the tabular
        learner's episodes, alpha, gamma, envs, or another learner's length, then the seed. A
        cell's runs are of the learners of its kind (one arm or several) among ``learners``."""
        out = []
        for cell, (rows, cols) in itertools.product(self.cells, self.sizes):
            for learner in self.learners_of(cell):
                if learner == TABULAR:
                    states = (rows * cols + 2) * 4 ** (rows * cols)
                    for e, a, g, n, s in itertools.product(self.episodes or (default_episodes(states),), self.alpha,
                                                           self.gamma, self.envs or (default_envs(states),), self.seeds):
                        out.append(Run(cell, rows, cols, s, e, a, g, n))
                elif learner == NEURAL:
                    for t, s in itertools.product(self.steps or (_neural_steps(),), self.seeds):
                        out.append(Run(cell, rows, cols, s, 0, 1.0, 1.0, 0, learner, t))
                else:
                    for e, s in itertools.product(self.episodes or (TEAM_EPISODES,), self.seeds):
                        out.append(Run(cell, rows, cols, s, e, 1.0, 1.0, 0, learner))
        return tuple(out)

    def learners_of(self, cell: str) -> tuple[str, ...]:
        """The learners among :attr:`learners` that train ``cell``: those of its kind, one arm
        (:data:`ONE_ARM`) or several (:data:`SEVERAL_ARMS`)."""
        kind = SEVERAL_ARMS if _several_arms(cell) else ONE_ARM
        return tuple(x for x in self.learners if x in kind)

    def override(self, **values: Any) -> SweepSpec:
        """This spec with ``values`` in place of its own (None values ignored): flags over a file."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})


def _neural_steps() -> int:
    """The neural learner's default length (NeuralConfig's; read only when a sweep has one)."""
    from lvibra.learning.neural.dqn import NeuralConfig

    return NeuralConfig().steps


def _several_arms(cell: str) -> bool:
    """Whether ``cell`` (a shipped name or a file) has several arms (LvibraError when it does not load)."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell

    return isinstance(load_any_cell(cell), SharedCellSpec)


def _check_size(rows: Any, cols: Any, tabular: bool) -> None:
    if any(isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_SIDE for v in (rows, cols)):
        raise ParameterError("sizes", f"= {rows}x{cols}: each size is ROWSxCOLS with 1 to {MAX_SIDE} of each, e.g. 2x2")
    if not tabular:
        return
    from lvibra.cell.layout import Layout
    from lvibra.learning.tables import check_size

    try:
        check_size(Layout(rows, cols), 4 ** (rows * cols))
    except LvibraError as exc:
        raise ParameterError("sizes", f"= {rows}x{cols} is too large for the tabular learner: {str(exc).split(';')[0]}; "
                             "use a smaller size") from None


def _check_option(name: str, **option: Any) -> None:
    """ParameterError naming ``name`` when QConfig refuses ``option``."""
    try:
        QConfig(**option)
    except ParameterError as exc:
        raise ParameterError(name, exc.detail) from None


def _text(values: Iterable[Any]) -> str:
    return ",".join(f"{v[0]}x{v[1]}" if isinstance(v, tuple) else str(v) for v in values)


def check_cells(spec: SweepSpec) -> None:
    """LvibraError unless every cell of ``spec`` loads, has runs (a learner of its kind) and
    fits every size for each of its learners (what a front end checks before any work)."""
    for cell, (rows, cols) in itertools.product(spec.cells, spec.sizes):
        learners = spec.learners_of(cell)
        if not learners:
            several = _several_arms(cell)
            raise LvibraError(f"--cells {cell}: it has {'several arms' if several else 'one arm'}, and none of "
                              f"--learners {','.join(spec.learners)} learns such a cell; its learners are "
                              f"{', '.join(SEVERAL_ARMS if several else ONE_ARM)}")
        for learner in learners:
            check_learner(cell, rows, cols, learner)


@dataclass(frozen=True)
class SweepJob:
    """What every run of a sweep shares: where it writes and how it is evaluated."""

    directory: Path
    """The sweep's folder (absolute: a Tune trial runs in a folder of its own)."""
    tables: int | str = TABLES
    table_seed: int = 0
    cache: bool = True
    """Use the on-disk motion-model cache."""

    def policy_path(self, run: Run) -> Path:
        """``DIR/policies/<id>.npz``."""
        return self.directory / "policies" / f"{run.id}.npz"

    def row_path(self, run: Run) -> Path:
        """``DIR/runs/<id>.json``."""
        return self.directory / "runs" / f"{run.id}.json"

    def settings(self, run: Run) -> dict[str, Any]:
        """The fields a row of ``run`` holds before it is run: its settings and the evaluation's
        (``learner`` and ``steps`` for a learner but the one-arm Q-table, whose rows are as
        they were before the sweep trained others)."""
        own = {} if run.learner == TABULAR else {"learner": run.learner, "steps": run.steps}
        return {"run": run.id, **own, "cell": run.cell, "rows": run.rows, "cols": run.cols, "seed": run.seed,
                "episodes": run.episodes, "alpha": run.alpha, "gamma": run.gamma, "envs": run.envs,
                "policy": f"policies/{run.id}.npz", "tables": self.tables, "table_seed": self.table_seed}


def done_row(job: SweepJob, run: Run) -> dict[str, Any] | None:
    """The row of ``run`` when it is done: its row file reads, names the run's settings and the
    policy file's sha256 matches; None otherwise (a damaged or stale row is not trusted)."""
    try:
        row = json.loads(job.row_path(run).read_text(encoding="utf-8"))
        settings = rounded(job.settings(run))
        if not isinstance(row, dict) or any(row.get(k) != v for k, v in settings.items()):
            return None
        return row if row.get("policy_sha256") == sha256_of(job.policy_path(run)) else None
    except (OSError, ValueError):
        return None


def run_one(job: SweepJob, run: Run) -> dict[str, Any]:
    """Train ``run`` (resuming the checkpoint a dead worker left), evaluate it, write its row
    last; the row. A run already done is not run again."""
    row = done_row(job, run)
    if row is not None:
        return row
    if run.learner != TABULAR:
        return run_learner(job, run)
    from lvibra.cell.spec import load_cell
    from lvibra.learning.tabular.checkpoint import checkpoint_path
    from lvibra.learning.tabular.train import target_for, train_policy
    from lvibra.motion.build import build_motion_model

    started = time.perf_counter()
    cell = load_cell(run.cell, run.rows, run.cols)
    model = build_motion_model(cell, cache=job.cache)
    target = target_for(cell, model, "time")
    config, output = run.config(), job.policy_path(run)
    resume = checkpoint_path(output).is_file()
    try:
        policy, state = train_policy(target, config, output, resume=resume)
    except PolicyFileError:  # a damaged checkpoint is only lost time: train afresh
        checkpoint_path(output).unlink(missing_ok=True)
        policy, state = train_policy(target, config, output)
    row = {**job.settings(run), "policy_sha256": sha256_of(output),
           **evaluate(model, target.mdp, policy.learner.greedy, job.tables, job.table_seed),
           "q_updates": int(state.updates), "wall_s": time.perf_counter() - started}
    write_json(job.row_path(run), row)
    return rounded(row)


def evaluate(model: Any, mdp: Any, greedy: np.ndarray, tables: int | str, table_seed: int) -> dict[str, Any]:
    """``greedy`` from home on the evaluation tables (on its MDP, all at once: the times ``lvibra
    evaluate`` finds), figured by :mod:`lvibra.scale.evaluate`: the share finished; over those,
    mean times [s] and learned / optimum (mean, worst; None if none); the share optimal."""
    from lvibra.learning.tabular.qlearning import rollout
    from lvibra.scale.evaluate import Evaluation, one_arm_optimum
    from lvibra.scale.tables import evaluation_tables

    layout = mdp.layout
    cells = evaluation_tables(layout.rows, layout.cols, tables, table_seed)
    configs = (cells.astype(np.int64) * 4 ** np.arange(layout.n_cells, dtype=np.int64)).sum(axis=1)
    learned, finished = rollout(mdp, greedy, layout.state(layout.start_location, configs))
    return figures_of(Evaluation("", layout.rows, layout.cols, "", str(tables), table_seed, cells,
                                 np.where(finished, learned, np.nan), one_arm_optimum(model, cells),
                                 np.zeros(len(cells), dtype=np.int32)))


Progress = Callable[[int, int], None]
"""``progress(done, total)``: once as a sweep starts (the runs already done), then as each run finishes."""
Task = Callable[[SweepJob, Run], dict[str, Any]]
"""What runs one run in a worker (:func:`run_one`)."""


def run_sweep(spec: SweepSpec, directory: Path | str, runner: Runner, progress: Progress | None = None,
              cache: bool = True, task: Task = run_one) -> list[dict[str, Any]]:
    """Run every run of ``spec`` not yet done in ``directory`` where ``runner`` says (Ray Tune
    trials with the ray backend), write ``directory/results.csv``; the rows in the spec's order."""
    job = prepare(spec, directory, cache)
    runs = spec.runs()
    todo = [run for run in runs if done_row(job, run) is None]
    done = len(runs) - len(todo)
    if progress is not None:
        progress(done, len(runs))

    def finished(_i: int, _row: Any) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, len(runs))

    if todo and runner.backend is Backend.RAY:
        from lvibra.scale.sweep_tune import tune_runs

        tune_runs(job, todo, runner, task, finished)
    elif todo:
        runner.map(task, job, todo, finished)
    rows = []
    for run in runs:
        row = done_row(job, run)
        if row is None:
            raise LvibraError(f"run {run.id} wrote no valid row to {job.row_path(run)}")
        rows.append(row)
    write_results(job.directory / "results.csv", rows)
    return rows


def prepare(spec: SweepSpec, directory: Path | str, cache: bool = True) -> SweepJob:
    """The job of a sweep in ``directory``, its folders made (OutputError when they cannot be)."""
    directory = Path(directory).absolute()
    for folder in (directory, directory / "policies", directory / "runs"):
        try:
            folder.mkdir(parents=folder == directory, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot make the sweep folder {folder}: {exc.strerror or exc}") from None
    return SweepJob(directory, spec.tables, spec.table_seed, cache)


def write_results(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """``rows`` as CSV (:data:`COLUMNS`), atomically."""
    out = io.StringIO()
    writer = csv.DictWriter(out, COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: ("" if v is None else v) for k in COLUMNS for v in [{"learner": TABULAR, **row}.get(k)]}
                     for row in rows)
    atomic_write_text(path, out.getvalue())

