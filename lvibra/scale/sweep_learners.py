"""A sweep's runs of the learners other than the one-arm Q-table: the neural learner (one arm or
several) and the tabular learners of several arms (``central``, ``independent``).

A run trains as ``lvibra train`` does (:func:`lvibra.learning.neural.neural_train.train_neural`,
:func:`lvibra.learning.team_learn.train`), writes its policy file where the sweep keeps it (a
neural run checkpoints next to it and resumes that checkpoint when its worker died), and is
evaluated as ``lvibra evaluate`` evaluates a policy file
(:func:`lvibra.scale.evaluate.evaluate_chunk`): on one arm against the closed-form optimum, on
several against the exact minimum makespan (A*). Its row has the one-arm Q-table's fields, with
``q_updates`` empty.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

from lvibra.errors import LvibraError
from lvibra.io import rounded, write_json

TABULAR, NEURAL = "tabular", "neural"
LEARNERS = (TABULAR, NEURAL, "central", "independent")
"""Who a sweep can train: the one-arm Q-table (``tabular``), the neural learner (one arm or
several) and the tabular learners of several arms (``central``, ``independent``)."""
ONE_ARM, SEVERAL_ARMS = (TABULAR, NEURAL), (NEURAL, "central", "independent")
"""The learners of a cell of one arm, and of several."""
EXACT_CELLS = 9
"""The most cells of a grid of several arms a sweep evaluates: its yardstick is the exact A*."""


def check_learner(cell: str, rows: int, cols: int, learner: str) -> None:
    """LvibraError unless ``learner`` trains ``cell`` at rows x cols and the sweep can evaluate it."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell

    spec = load_any_cell(cell, rows, cols)  # a grid that does not fit the table fails here
    if learner == TABULAR:
        from lvibra.learning.tabular.train import check_trainable

        check_trainable(spec, "time")  # type: ignore[arg-type]
        return
    if not isinstance(spec, SharedCellSpec):
        return  # the neural learner plays any grid of one arm
    if rows * cols > EXACT_CELLS:
        raise LvibraError(f"--sizes {rows}x{cols}: a sweep of several arms is evaluated against the exact makespan, "
                          f"whose search reaches {EXACT_CELLS} cells; give a size of at most {EXACT_CELLS} cells")
    if learner != NEURAL:
        from lvibra.learning.team_learner import check_grid

        check_grid(rows, cols)


def run_learner(job: Any, run: Any) -> dict[str, Any]:
    """Train ``run`` (a :class:`lvibra.scale.sweep.Run` of ``job``, a :class:`lvibra.scale.sweep.SweepJob`) (resuming the checkpoint a dead worker left), evaluate its policy file,
    write its row last; the row."""
    from lvibra.cell.shared import SharedCellSpec, load_any_cell
    from lvibra.learning.tabular.checkpoint import checkpoint_path, output_lock

    started = time.perf_counter()
    spec = load_any_cell(run.cell, run.rows, run.cols)
    output = job.policy_path(run)
    resume = checkpoint_path(output).is_file()
    with output_lock(output):
        if isinstance(spec, SharedCellSpec):
            _train_team(job, run, spec, output, resume)
        else:
            _train_one_arm(job, run, spec, output, resume)
    row = {**job.settings(run), "policy_sha256": sha256_of(output), **_evaluate(job, run, output.read_bytes()),
           "q_updates": None, "wall_s": time.perf_counter() - started}
    write_json(job.row_path(run), row)
    return rounded(row)


def _train_one_arm(job: Any, run: Any, spec: Any, output: Any, resume: bool) -> None:
    from lvibra.learning.neural.dqn import NeuralConfig
    from lvibra.learning.neural.neural_train import neural_target, train_neural
    from lvibra.motion.build import build_motion_model

    target = neural_target(spec, [(run.rows, run.cols)], lambda s: build_motion_model(s, cache=job.cache))
    train_neural(target, NeuralConfig(steps=run.steps, seed=run.seed), output, resume=resume)


def _train_team(job: Any, run: Any, spec: Any, output: Any, resume: bool) -> None:
    from lvibra.learning.tabular.checkpoint import checkpoint_path
    from lvibra.learning.team_learn import save_team_policy, train
    from lvibra.learning.team_learner import TeamConfig
    from lvibra.task.build import build_team

    neural = run.learner == NEURAL
    team = build_team(spec, cache=job.cache)
    config = TeamConfig(run.steps if neural else run.episodes, seed=run.seed)
    ckpt = checkpoint_path(output) if neural else None
    learner = train(team, run.learner, config, None, ckpt, resume and neural)
    save_team_policy(output, learner, spec, team, config)
    if ckpt is not None:
        ckpt.unlink(missing_ok=True)


def _evaluate(job: Any, run: Any, policy: bytes) -> dict[str, Any]:
    """The policy's figures on the sweep's evaluation tables (:func:`figures_of`)."""
    import numpy as np

    from lvibra.scale.evaluate import Evaluation, EvaluationJob, evaluate_chunk
    from lvibra.scale.tables import evaluation_tables

    cells = evaluation_tables(run.rows, run.cols, job.tables, job.table_seed)
    found = evaluate_chunk(EvaluationJob(run.cell, run.rows, run.cols, policy, job.cache), cells)
    return figures_of(Evaluation(run.cell, run.rows, run.cols, "", str(job.tables), job.table_seed, cells,
                                 found["learned_s"], found["optimum_s"], np.asarray(found["steps"])))


def figures_of(evaluation: Any) -> dict[str, Any]:
    """A row's figures of a :class:`lvibra.scale.evaluate.Evaluation`: the share finished; over
    those, mean times [s] and learned / optimum (mean, worst; None if none); the share optimal."""
    figures = evaluation.summary()
    n, done = figures["tables"], figures["finished"]
    return {"finished": done / n,
            "learned_mean_s": figures["learned_total_s"] / done if done else None,
            "optimum_mean_s": figures["optimum_total_s"] / done if done else None,
            "ratio_mean": figures["mean_ratio"], "ratio_worst": figures["worst_ratio"],
            "optimal_share": figures["optimal"] / n}


def sha256_of(path: Path) -> str:
    """The sha256 of a file's bytes, in hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()
