"""A sweep: the one-arm tabular Q-learner trained over a grid of settings, each run evaluated
against the closed-form optimum, on Ray Tune, a process pool or this process.

The grid is cells x sizes x episodes x alpha x gamma x envs x seeds (:class:`SweepSpec`, read
from the ``[sweep]`` table of a TOML file by :func:`load_sweep`). Each run has an id made of its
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
import hashlib
import io
import itertools
import json
import re
import time
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import LvibraError, OutputError, ParameterError, PolicyFileError
from lvibra.io import atomic_write_text, rounded, write_json
from lvibra.learning.tabular.config import QConfig, default_envs, default_episodes
from lvibra.scale.runner import Backend, Runner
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
    "optimal_share", "q_updates", "wall_s",
)
"""The fields of a result row, in the order of ``results.csv``."""
KEYS = ("cells", "sizes", "seeds", "episodes", "alpha", "gamma", "envs", "tables", "table_seed")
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

    @property
    def id(self) -> str:
        """The run's name, from its settings (file-name safe): ``panda-2x2-e20000-a1-g1-n64-s0``."""
        return (f"{cell_label(self.cell)}-{self.rows}x{self.cols}-e{self.episodes}-a{_number(self.alpha)}"
                f"-g{_number(self.gamma)}-n{self.envs}-s{self.seed}")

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
    seeds: tuple[int, ...] = (0,)
    episodes: tuple[int, ...] = ()
    """Training episodes; empty: the recommended count of each size (20 per state, at least 50 000)."""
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
        for name in ("cells", "sizes", "seeds", "episodes", "alpha", "gamma", "envs"):
            values = getattr(self, name)
            if not isinstance(values, tuple):
                raise ParameterError(name, f"must be a tuple of values, not {type(values).__name__}")
            if name not in ("episodes", "envs") and not values:
                raise ParameterError(name, "is empty; give at least one value")
            if len(set(values)) != len(values):
                raise ParameterError(name, f"= {_text(values)} names a value twice")
        for cell in self.cells:
            if not isinstance(cell, str) or not cell.strip():
                raise ParameterError("cells", f"must be cell names or cell files, not {cell!r}")
        for rows, cols in self.sizes:
            _check_size(rows, cols)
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
        count = len(self.cells) * len(self.sizes) * len(self.seeds) * len(self.alpha) * len(self.gamma) \
            * max(1, len(self.episodes)) * max(1, len(self.envs))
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
        """Every run of the grid, in a fixed order: cell, size, episodes, alpha, gamma, envs, seed."""
        out = []
        for cell, (rows, cols) in itertools.product(self.cells, self.sizes):
            states = (rows * cols + 2) * 4 ** (rows * cols)
            episodes = self.episodes or (default_episodes(states),)
            envs = self.envs or (default_envs(states),)
            for e, a, g, n, s in itertools.product(episodes, self.alpha, self.gamma, envs, self.seeds):
                out.append(Run(cell, rows, cols, s, e, a, g, n))
        return tuple(out)

    def override(self, **values: Any) -> SweepSpec:
        """This spec with ``values`` in place of its own (None values ignored): flags over a file."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})


def _check_size(rows: Any, cols: Any) -> None:
    if any(isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_SIDE for v in (rows, cols)):
        raise ParameterError("sizes", f"= {rows}x{cols}: each size is ROWSxCOLS with 1 to {MAX_SIDE} of each, e.g. 2x2")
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


def parse_sizes(text: str) -> tuple[tuple[int, int], ...]:
    """``"2x2,3x3"`` -> ((2, 2), (3, 3)); ParameterError naming ``sizes`` otherwise."""
    out = []
    for part in str(text).split(","):
        rows, sep, cols = part.strip().lower().partition("x")
        if not sep or not rows.isdigit() or not cols.isdigit():
            raise ParameterError("sizes", f"= {text!r}: each size is ROWSxCOLS, e.g. 2x2,3x3")
        out.append((int(rows), int(cols)))
    return tuple(out)


def parse_ints(text: str, name: str) -> tuple[int, ...]:
    """``"0,1,2"`` or ``"0-4"`` (or both: ``"0-2,7"``) -> the whole numbers; ParameterError
    naming ``name`` otherwise."""
    out: list[int] = []
    for part in str(text).split(","):
        first, dash, last = part.strip().partition("-")
        if not first.isdigit() or (dash and not last.isdigit()) or (dash and int(last) < int(first)):
            raise ParameterError(name, f"= {text!r}: give whole numbers >= 0 separated by commas, or a range "
                                 "FIRST-LAST, e.g. 0,1,2 or 0-4")
        if int(last if dash else first) - int(first) + 1 + len(out) > MAX_RUNS:
            raise ParameterError(name, f"= {text!r} gives more than {MAX_RUNS:,} values; a sweep has at most "
                                 f"{MAX_RUNS:,} runs")
        out.extend(range(int(first), int(last if dash else first) + 1))
    return tuple(out)


def parse_floats(text: str, name: str) -> tuple[float, ...]:
    """``"0.5,1"`` -> (0.5, 1.0); ParameterError naming ``name`` otherwise."""
    try:
        return tuple(float(part) for part in str(text).split(","))
    except ValueError:
        raise ParameterError(name, f"= {text!r}: give numbers separated by commas, e.g. 0.5,1") from None


def parse_cells(text: str) -> tuple[str, ...]:
    """``"panda,ur5"`` -> ("panda", "ur5")."""
    return tuple(part.strip() for part in str(text).split(","))


def spec_of(table: Mapping[str, Any], source: str = "the sweep") -> SweepSpec:
    """The spec of a sweep file's ``[sweep]`` table; LvibraError naming ``source`` and the key
    when a key is unknown or a value is wrong."""
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise LvibraError(f"{source}: [sweep] has no key {unknown[0]!r}; the keys are {', '.join(KEYS)}")
    values: dict[str, Any] = {}
    try:
        for key, value in table.items():
            if key in ("tables", "table_seed"):
                values[key] = value
                continue
            items = tuple(value) if isinstance(value, list) else (value,)
            if key == "sizes":
                items = tuple(s for item in items for s in parse_sizes(item)) if all(
                    isinstance(i, str) for i in items) else items
                if not all(isinstance(i, tuple) for i in items):
                    raise ParameterError("sizes", f"= {value!r}: give sizes as strings, e.g. [\"2x2\", \"3x3\"]")
            values[key] = items
        return SweepSpec(**values)
    except ParameterError as exc:
        raise LvibraError(f"{source}: [sweep] {exc.parameter} {exc.detail.removeprefix('= ')}") from None


def load_sweep(path: Path | str) -> SweepSpec:
    """The spec of a sweep file (TOML with a ``[sweep]`` table of :data:`KEYS`)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LvibraError(f"sweep file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LvibraError(f"cannot read sweep file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise LvibraError(f"sweep file {path} is not valid TOML: {exc}") from None
    extra = sorted(set(data) - {"sweep"})
    if extra or not isinstance(data.get("sweep"), dict):
        what = f"has a table {extra[0]!r}" if extra else "has no [sweep] table"
        raise LvibraError(f"sweep file {path} {what}; put the sweep's keys ({', '.join(KEYS)}) under [sweep]")
    return spec_of(data["sweep"], str(path))


def check_cells(spec: SweepSpec) -> None:
    """LvibraError unless every cell of ``spec`` loads and is a one-arm cell the tabular
    learner trains at every size (what a front end checks before any work)."""
    from lvibra.cell.spec import load_cell
    from lvibra.learning.tabular.train import check_trainable

    for cell, (rows, cols) in itertools.product(spec.cells, spec.sizes):
        check_trainable(load_cell(cell, rows, cols), "time")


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
        """The fields a row of ``run`` holds before it is run: its settings and the evaluation's."""
        return {"run": run.id, "cell": run.cell, "rows": run.rows, "cols": run.cols, "seed": run.seed,
                "episodes": run.episodes, "alpha": run.alpha, "gamma": run.gamma, "envs": run.envs,
                "policy": f"policies/{run.id}.npz", "tables": self.tables, "table_seed": self.table_seed}


def sha256_of(path: Path) -> str:
    """The sha256 of a file's bytes, in hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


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
    figures = Evaluation("", layout.rows, layout.cols, "", str(tables), table_seed, cells,
                         np.where(finished, learned, np.nan), one_arm_optimum(model, cells),
                         np.zeros(len(cells), dtype=np.int32)).summary()
    n, done = figures["tables"], figures["finished"]
    return {"finished": done / n,
            "learned_mean_s": figures["learned_total_s"] / done if done else None,
            "optimum_mean_s": figures["optimum_total_s"] / done if done else None,
            "ratio_mean": figures["mean_ratio"], "ratio_worst": figures["worst_ratio"],
            "optimal_share": figures["optimal"] / n}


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
    writer.writerows({k: ("" if row.get(k) is None else row.get(k)) for k in COLUMNS} for row in rows)
    atomic_write_text(path, out.getvalue())

