"""A sweep's runs as Ray Tune trials: one trial per run, one CPU each, retried when its worker dies.

Each trial calls the sweep's task (:func:`lvibra.scale.sweep.run_one`), which writes the run's
policy and row in the sweep's folder and resumes the checkpoint a dead attempt left, and reports
the row's figures with ``tune.report``. Tune keeps its own records under ``DIR/tune``; the rows
are read back from ``DIR/runs`` (:func:`lvibra.scale.sweep.run_sweep`). Tune's console output
goes to stderr: stdout is for results.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from lvibra.errors import LvibraError
from lvibra.scale.runner import (
    Runner,
    WorkerLost,
    import_ray,
    lvibra_cause,
    ray_session,
)

METRICS = ("finished", "ratio_mean", "ratio_worst", "optimal_share", "q_updates", "wall_s")
"""The row's fields a trial reports to Tune."""
ERROR = "lvibra_error"
"""The metric a trial reports its run's own error in."""
EXPERIMENT = "sweep"
"""The name of Tune's experiment under ``DIR/tune``."""


def _trainable(task: Callable[[Any, Any], dict[str, Any]], job: Any, runs: dict[str, Any]) -> Callable[[dict[str, Any]], None]:
    """Tune's function trainable: the run its config names, through ``task``."""

    def trial(config: dict[str, Any]) -> None:
        from ray import tune

        try:
            row = task(job, runs[config["run"]])
        except LvibraError as error:  # the run's own error: reported, not retried (it would recur)
            tune.report({ERROR: str(error)})
            return
        tune.report({key: row.get(key) for key in METRICS if row.get(key) is not None})

    return trial


def tune_runs(job: Any, runs: Sequence[Any], runner: Runner, task: Callable[[Any, Any], dict[str, Any]],
              finished: Callable[[int, Any], None] | None = None) -> None:
    """``task(job, run)`` for each of ``runs`` (each named by its ``id``), as Tune trials on Ray (started here with the runner's CPUs, or joined at
    its address); ``finished(i, None)`` as run i's trial completes. WorkerLost when a trial
    failed more than ``runner.retries`` times on dead workers; a run's own error is raised again."""
    import_ray()
    from ray import tune

    # Tune's own Ctrl-C handler would stop the trials and return as if done; lvibra's stops the
    # command (the finished runs' rows are kept; the rest resume).
    os.environ.setdefault("TUNE_DISABLE_SIGINT_HANDLER", "1")
    # Tune's newer console output prints its experiment's table whatever the verbosity; the
    # older one is silent at verbose=0 (lvibra's bar and status lines say what goes on).
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    with ray_session(runner):
        by_id = {run.id: run for run in runs}
        index = {run.id: i for i, run in enumerate(runs)}
        tuner = tune.Tuner(
            tune.with_resources(_trainable(task, job, by_id), {"cpu": 1}),
            param_space={"run": tune.grid_search(list(by_id))},
            tune_config=tune.TuneConfig(max_concurrent_trials=None if runner.address else runner.n_workers),
            run_config=tune.RunConfig(
                storage_path=str(job.directory / "tune"), name=EXPERIMENT, verbose=0,
                failure_config=tune.FailureConfig(max_failures=runner.retries),
                callbacks=[_Finished(index, finished)],
            ),
        )
        with contextlib.redirect_stdout(sys.stderr):
            results = tuner.fit()
        for result in (results[i] for i in range(len(results))):
            run, metrics = (result.config or {}).get("run", "?"), result.metrics or {}
            if result.error is not None:
                raise _error_of(result.error, run, runner.retries)
            if metrics.get(ERROR):
                raise LvibraError(f"run {run}: {metrics[ERROR]}")


def _error_of(error: BaseException, run: str, retries: int) -> BaseException:
    """The error to raise for a failed trial: the run's own (an LvibraError), else WorkerLost."""
    cause = lvibra_cause(error)
    if cause is not None:
        return cause
    return WorkerLost(f"run {run}: its trial failed {retries + 1} times ({type(error).__name__}: "
                      f"{str(error).splitlines()[0] if str(error) else ''})")


def _callback_base() -> type:
    import_ray()
    from ray import tune

    return tune.Callback


class _Finished(_callback_base()):  # type: ignore[misc]
    """Tune callback: ``finished(i, None)`` in the driver as run i's trial completes."""

    def __init__(self, index: dict[str, int], finished: Callable[[int, Any], None] | None) -> None:
        self.index = index
        self.finished = finished

    def __getstate__(self) -> dict[str, Any]:
        """Tune pickles its callbacks with the experiment (tuner.pkl); ``finished`` may hold a
        progress bar (a lock), and is only the live driver's: it is left out."""
        return {"index": self.index, "finished": None}

    def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        """Tell ``finished`` (Tune calls this in the driver)."""
        if self.finished is not None:
            self.finished(self.index[trial.config["run"]], None)
