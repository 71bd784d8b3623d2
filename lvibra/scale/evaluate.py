"""A policy's task time against the optimum over many start tables, in chunks.

Every table is played from home with the policy's greedy choices on the cell's motion model
(real durations: :func:`lvibra.learning.plan.run_controller`) and compared with the exact
optimum in closed form (:mod:`lvibra.learning.solvers.closed_form`). On a two-arm cell, the policy's
makespan (:func:`lvibra.task.play.run`) is compared with the exact minimum makespan
of the arms' game (A*, :func:`lvibra.learning.solvers.team_plan.exact`): seconds per table on 3x3,
which is what spreading the tables over many workers is for. The tables are drawn once
(:func:`lvibra.scale.tables.evaluation_tables`) and split into chunks of ``chunk`` tables; a
chunk's figures depend on its tables alone, so the report is the same wherever and however
many at a time the chunks run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import ParameterError
from lvibra.scale.cells import Loaded, load, policy_file, worker_cached
from lvibra.scale.runner import Runner
from lvibra.scale.tables import evaluation_tables, table_of

CHUNK = 512
"""Tables per chunk."""
OPTIMAL = 1e-9
"""A table is played at the optimum when its task time is within this of the optimum [s]."""


@dataclass(frozen=True)
class EvaluationJob:
    """What every chunk of an evaluation shares."""

    cell: str
    """The cell's name or file (a file must be where every worker can read it)."""
    rows: int
    cols: int
    policy: bytes
    """The policy file's contents (sent to the workers, so its path need not be theirs)."""
    cache: bool = True


def _loaded(job: EvaluationJob) -> Loaded:
    def build() -> Loaded:
        with policy_file(job.policy) as path:
            return load(job.cell, job.rows, job.cols, path, job.cache)

    return worker_cached(job, build)


def evaluate_chunk(job: EvaluationJob, cells: np.ndarray) -> dict[str, np.ndarray]:
    """The figures of tables ``cells`` (T, n): the policy's task time [s] (two arms: its
    makespan; NaN where it does not finish), the optimum [s] and the actions taken."""
    from lvibra.learning.modes import Solver
    from lvibra.learning.plan import run_controller

    loaded = _loaded(job)
    model, controller = loaded.model, loaded.policy
    if loaded.several:
        return _team_chunk(job, model, controller, cells)
    optimum = one_arm_optimum(model, cells)
    learned = np.full(len(cells), np.nan)
    steps = np.zeros(len(cells), dtype=np.int32)
    for i, row in enumerate(cells):
        plan = run_controller(model, table_of(job.rows, job.cols, row), controller, Solver.POLICY)
        steps[i] = len(plan.steps)
        if plan.done:
            learned[i] = plan.total_s
    return {"learned_s": learned, "optimum_s": optimum, "steps": steps}


def one_arm_optimum(model: Any, cells: np.ndarray) -> np.ndarray:
    """(T,) the least task time [s] of each table ``cells`` (T, n) from home, in closed form."""
    from lvibra.learning.mdp import ActionTimes
    from lvibra.learning.solvers.closed_form import Distances, optimal_time

    layout, times = model.layout, ActionTimes.of(model)
    return np.asarray(optimal_time(times, Distances.of(layout, times), layout.start_location,
                                   cells.astype(np.int64)), dtype=float)


def _team_chunk(job: EvaluationJob, team: Any, learner: Any, cells: np.ndarray) -> dict[str, np.ndarray]:
    """Several arms: the policy's greedy play against the exact minimum makespan (A*)."""
    from lvibra.learning.solvers.team_plan import exact
    from lvibra.task.play import run

    learned, optimum = np.full(len(cells), np.nan), np.zeros(len(cells))
    steps = np.zeros(len(cells), dtype=np.int32)
    for i, row in enumerate(cells):
        table = table_of(job.rows, job.cols, row)
        plan = run(team, table, learner, "policy")
        steps[i] = sum(a.action != "wait" for a in plan.steps)
        if plan.done:
            learned[i] = plan.total_s
        optimum[i] = exact(team, table).total_s
    return {"learned_s": learned, "optimum_s": optimum, "steps": steps}


@dataclass(frozen=True)
class Evaluation:
    """The figures of a policy over its tables."""

    cell: str
    rows: int
    cols: int
    policy: str
    tables: str
    """``all`` or the count asked for."""
    seed: int
    cells: np.ndarray
    """(T, n) the tables."""
    learned_s: np.ndarray
    """(T,) the policy's task time [s]; NaN where it did not finish."""
    optimum_s: np.ndarray
    steps: np.ndarray

    @property
    def finished(self) -> np.ndarray:
        return ~np.isnan(self.learned_s)

    @property
    def ratio(self) -> np.ndarray:
        """(T,) learned / optimum; inf where the policy did not finish."""
        return np.where(self.finished, self.learned_s / self.optimum_s, np.inf)

    def summary(self) -> dict[str, Any]:
        done = self.finished
        ratio = self.ratio[done]
        worst = int(np.argmax(np.where(done, self.ratio, -np.inf))) if done.any() else -1
        unfinished = [str(table_of(self.rows, self.cols, c)) for c in self.cells[~done][:10]]
        return {
            "cell": self.cell, "rows": self.rows, "cols": self.cols, "policy": self.policy,
            "tables": len(self.cells), "asked": self.tables, "seed": self.seed,
            "finished": int(done.sum()), "optimal": int(np.sum(done & (self.learned_s <= self.optimum_s + OPTIMAL))),
            "mean_ratio": float(ratio.mean()) if len(ratio) else None,
            "worst_ratio": float(ratio.max()) if len(ratio) else None,
            "worst_table": str(table_of(self.rows, self.cols, self.cells[worst])) if worst >= 0 else None,
            "learned_total_s": float(self.learned_s[done].sum()),
            "optimum_total_s": float(self.optimum_s[done].sum()),
            "unfinished_tables": unfinished,
        }

    def csv(self) -> str:
        """One line per table: table, learned [s] (empty: not finished), optimum [s], ratio, actions."""
        lines = ["table,learned_s,optimum_s,ratio,actions"]
        for cells, learned, optimum, ratio, steps in zip(self.cells, self.learned_s, self.optimum_s, self.ratio,
                                                         self.steps, strict=True):
            done = not math.isnan(learned)
            lines.append(f"\"{table_of(self.rows, self.cols, cells)}\",{f'{learned:.9f}' if done else ''},"
                         f"{optimum:.9f},{f'{ratio:.9f}' if done else ''},{steps}")
        return "\n".join(lines) + "\n"


def evaluate_policy(cell: str, rows: int | None, cols: int | None, policy: Path | str, tables: int | str = "all", seed: int = 0,
                    runner: Runner | None = None, chunk: int = CHUNK, cache: bool = True,
                    progress: Callable[[int, int], None] | None = None) -> Evaluation:
    """Evaluate the policy file ``policy`` (one arm: tabular or neural; two arms: a two-arm
    policy file) on ``cell``'s rows x cols grid (None: the file's) over ``tables``
    (``all`` or a count, drawn with ``seed``), its chunks run by ``runner`` (default: Ray when
    installed, else a local pool). ``progress(done, total)`` counts tables as chunks finish.
    PolicyFileError when the policy is not one of this cell and grid."""
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ParameterError("chunk", f"must be a whole number of tables >= 1, not {chunk!r}")
    layout = load(cell, rows, cols, policy, cache).layout  # the policy checked here, once, before any worker
    job = EvaluationJob(cell, layout.rows, layout.cols, Path(policy).read_bytes(), cache)
    cells = evaluation_tables(job.rows, job.cols, tables, seed)
    chunks = [cells[i:i + chunk] for i in range(0, len(cells), chunk)]
    runner = runner if runner is not None else Runner()
    parts = runner.map_counted(evaluate_chunk, job, chunks, progress)
    joined = {k: np.concatenate([p[k] for p in parts]) for k in ("learned_s", "optimum_s", "steps")}
    return Evaluation(cell, job.rows, job.cols, str(policy), str(tables), seed, cells, **joined)
