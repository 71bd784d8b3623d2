"""lvibra.scale.sweep and ``lvibra sweep``: the same rows and policy bytes on every backend, an
interrupted sweep resumes, a killed worker changes nothing, the figures agree with value
iteration, bad input is one line."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.run_control import stop_signals
from lvibra.scale.runner import Runner
from lvibra.scale.sweep import Run, SweepJob, SweepSpec, check_cells, run_one, run_sweep
from lvibra.scale.sweep_file import load_sweep

pytestmark = pytest.mark.slow  # Ray Tune and the pool

SPEC = SweepSpec(cells=("panda",), sizes=((2, 2),), seeds=(0, 1), episodes=(2000,), envs=(64,), tables=60)
"""Two seeds of panda 2x2, a few episodes each: seconds, not minutes."""


def _comparable(rows):
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def _policies(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((directory / "policies").glob("*.npz"))}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The sweep in this process: its folder and rows (the reference every backend must match)."""
    directory = tmp_path_factory.mktemp("local")
    return directory, run_sweep(SPEC, directory, Runner("local"))


class KillOnce:
    """The sweep's task, except that the first call for run ``victim`` kills its worker
    (``os._exit(9)``); ``marker`` records that it happened."""

    def __init__(self, marker: Path, victim: str) -> None:
        self.marker, self.victim = marker, victim

    def __call__(self, job: SweepJob, run: Run) -> dict:
        if run.id == self.victim and not self.marker.exists():
            self.marker.write_text("killed")
            os._exit(9)
        return run_one(job, run)


class Counting:
    """The sweep's task, recording which runs it was called for (the local backend only)."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def __call__(self, job: SweepJob, run: Run) -> dict:
        self.calls.append(run.id)
        return run_one(job, run)


def test_runs_have_stable_ids_and_files(local):
    directory, rows = local
    ids = ["panda-2x2-e2000-a1-g1-n64-s0", "panda-2x2-e2000-a1-g1-n64-s1"]
    assert [run.id for run in SPEC.runs()] == [row["run"] for row in rows] == ids
    for row in rows:
        assert json.loads((directory / "runs" / f"{row['run']}.json").read_text())["policy_sha256"] == row["policy_sha256"]
        assert (directory / row["policy"]).is_file()
    csv = (directory / "results.csv").read_text().splitlines()
    assert csv[0].startswith("run,cell,rows,cols,seed") and [line.split(",")[0] for line in csv[1:]] == ids
    assert Run("panda", 2, 2, 0, 20000, 0.0, 0.95, 64).id == "panda-2x2-e20000-a0-g0.95-n64-s0"


@pytest.mark.parametrize("workers", [1, 2])
def test_the_pool_gives_the_same_rows_and_policies(local, tmp_path, workers):
    directory, rows = local
    assert _comparable(run_sweep(SPEC, tmp_path, Runner("pool", workers=workers))) == _comparable(rows)
    assert _policies(tmp_path) == _policies(directory)


def test_ray_tune_gives_the_same_rows_and_policies_and_survives_a_killed_trial(local, tmp_path, ray_local):
    directory, rows = local
    marker = tmp_path / "killed"
    task = KillOnce(marker, rows[1]["run"])
    lock, seen = threading.Lock(), []  # a progress bar holds a lock: Tune must not need to pickle it

    def progress(done, total):
        with lock:
            seen.append((done, total))

    got = run_sweep(SPEC, tmp_path / "sweep", Runner("ray", workers=2, retries=2), progress=progress, task=task)
    assert marker.exists()  # the trial's worker did die once
    assert seen[0] == (0, 2) and seen[-1] == (2, 2)
    assert _comparable(got) == _comparable(rows)
    assert _policies(tmp_path / "sweep") == _policies(directory)
    assert (tmp_path / "sweep" / "tune").is_dir()


def test_a_killed_pool_worker_does_not_change_the_result(local, tmp_path):
    directory, rows = local
    marker = tmp_path / "killed"
    got = run_sweep(SPEC, tmp_path / "sweep", Runner("pool", workers=2), task=KillOnce(marker, rows[0]["run"]))
    assert marker.exists()
    assert _comparable(got) == _comparable(rows)
    assert _policies(tmp_path / "sweep") == _policies(directory)


def test_an_interrupted_sweep_redoes_only_the_runs_not_done(local, tmp_path):
    directory, rows = local
    shutil.copytree(directory, tmp_path, dirs_exist_ok=True)
    (tmp_path / "runs" / f"{rows[1]['run']}.json").unlink()  # stopped before its row was written
    (tmp_path / "results.csv").unlink()
    task = Counting()
    assert _comparable(run_sweep(SPEC, tmp_path, Runner("local"), task=task)) == _comparable(rows)
    assert task.calls == [rows[1]["run"]]
    assert (tmp_path / "results.csv").read_text().splitlines()[0].startswith("run,")
    # A policy that is not the one its row names is not trusted: that run is redone.
    (tmp_path / rows[0]["policy"]).write_bytes(b"damaged")
    task = Counting()
    assert _comparable(run_sweep(SPEC, tmp_path, Runner("local"), task=task)) == _comparable(rows)
    assert task.calls == [rows[0]["run"]]
    assert _policies(tmp_path) == _policies(directory)


def test_a_retried_run_resumes_its_checkpoint_to_the_same_policy(tmp_path, monkeypatch):
    """A run stopped mid-training (as a dying worker's would be) leaves a checkpoint; the
    run's next attempt resumes it and writes the policy an uninterrupted run writes."""
    from lvibra.cell.spec import load_cell
    from lvibra.errors import TrainingInterrupted
    from lvibra.learning.tabular.checkpoint import checkpoint_path
    from lvibra.learning.tabular.train import target_for, train_policy
    from lvibra.motion.build import build_motion_model

    run = Run("panda", 2, 2, 0, 20000, 1.0, 1.0, 64)  # long enough to be stopped on its way
    whole, cut = (SweepJob(tmp_path / name, SPEC.tables, SPEC.table_seed) for name in ("whole", "cut"))
    for job in (whole, cut):
        (job.directory / "policies").mkdir(parents=True)
        (job.directory / "runs").mkdir()
    spec = load_cell(run.cell, run.rows, run.cols)
    target = target_for(spec, build_motion_model(spec), "time")

    def stop_midway(snapshot):
        if snapshot.started > 0 and snapshot.finished < run.episodes:  # inside the loop, not after it
            signal.raise_signal(signal.SIGINT)  # what Ctrl-C does: the run checkpoints and stops

    with pytest.raises(TrainingInterrupted):
        train_policy(target, run.config(), cut.policy_path(run), progress=stop_midway)
    assert checkpoint_path(cut.policy_path(run)).is_file() and not cut.policy_path(run).exists()
    resumes = []

    def recorded(*args, **kwargs):
        resumes.append(kwargs.get("resume", False))
        return train_policy(*args, **kwargs)

    monkeypatch.setattr(sys.modules["lvibra.learning.tabular.train"], "train_policy", recorded)
    resumed = run_one(cut, run)
    assert resumes == [True]  # resumed, not trained afresh
    assert not checkpoint_path(cut.policy_path(run)).exists()
    assert _comparable([resumed]) == _comparable([run_one(whole, run)])
    assert cut.policy_path(run).read_bytes() == whole.policy_path(run).read_bytes()


def test_the_figures_agree_with_value_iteration(local):
    """The row's optimum is value iteration's on the 2x2 MDP; learned / optimum is >= 1."""
    from lvibra.cell.spec import load_cell
    from lvibra.learning.policy import load_policy
    from lvibra.learning.solvers.exact import value_iteration
    from lvibra.learning.tabular.qlearning import rollout
    from lvibra.learning.tabular.train import target_for
    from lvibra.motion.build import build_motion_model
    from lvibra.scale.tables import evaluation_tables

    directory, rows = local
    spec = load_cell("panda", 2, 2)
    mdp = target_for(spec, build_motion_model(spec), "time").mdp
    best = -value_iteration(mdp).v
    cells = evaluation_tables(2, 2, SPEC.tables, SPEC.table_seed).astype(np.int64)
    starts = (cells * 4 ** np.arange(4)).sum(axis=1)  # the arm at home: location 0
    for row in rows:
        learned, finished = rollout(mdp, load_policy(directory / row["policy"]).learner.greedy, starts)
        assert finished.mean() == pytest.approx(row["finished"])
        assert np.all(learned[finished] >= best[starts][finished] - 1e-9)
        assert best[starts][finished].mean() == pytest.approx(row["optimum_mean_s"], abs=1e-8)
        assert np.mean(learned[finished] / best[starts][finished]) == pytest.approx(row["ratio_mean"], abs=1e-8)
        assert 1.0 <= row["ratio_mean"] <= row["ratio_worst"]
        assert row["optimal_share"] == pytest.approx(np.mean(finished & (learned <= best[starts] + 1e-9)))


def test_stop_signals_catches_nothing_off_the_main_thread():
    before = signal.getsignal(signal.SIGINT)
    seen = []

    def body():
        with stop_signals() as stop:  # signal.signal would raise ValueError here
            seen.append((dict(stop), signal.getsignal(signal.SIGINT)))

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == [({}, before)]


def test_a_sweep_file_and_flags(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('[sweep]\ncells = ["panda"]\nsizes = ["2x2", "3x3"]\nseeds = [0, 1]\nalpha = [0, 1]\n'
                    'episodes = 5000\ntables = "all"\n')
    spec = load_sweep(path)
    assert spec.sizes == ((2, 2), (3, 3)) and spec.alpha == (0.0, 1.0) and spec.tables == "all"
    assert len(spec.runs()) == 8 and spec.runs()[0].id == "panda-2x2-e5000-a0-g1-n256-s0"
    assert spec.override(seeds=(4,), alpha=None).runs()[0].id == "panda-2x2-e5000-a0-g1-n256-s4"
    path.write_text("[sweep]\nseed = [1]\n")
    with pytest.raises(LvibraError, match=r"has no key 'seed'; the keys are cells, sizes, learners, seeds"):
        load_sweep(path)
    with pytest.raises(ParameterError, match=r"sizes = 4x4 is too large for the tabular learner"):
        SweepSpec(sizes=((4, 4),))


@pytest.mark.parametrize(("args", "message"), [
    (["--seeds", "0,x"], "--seeds '0,x': give whole numbers >= 0"),
    (["--alpha", "2"], "--alpha 2.0 must be 0 (the paper's 1/(1 + visits)) or in (0, 1]"),
    (["--sizes", "2by2"], "--sizes '2by2': each size is ROWSxCOLS"),
    (["--backend", "pool", "--address", "auto"], "--address is a Ray cluster's"),
    (["BAD"], "[sweep] has no key 'seed'"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    from lvibra.cli.entry import main

    (tmp_path / "bad.toml").write_text("[sweep]\nseed = [1]\n")
    args = [str(tmp_path / "bad.toml") if a == "BAD" else a for a in args]
    with pytest.raises(SystemExit) as exit_:
        main(["sweep", "-o", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_the_command_prints_the_table_and_writes_the_results(local, tmp_path):
    directory, rows = local
    result = subprocess.run(
        [sys.executable, "-m", "lvibra.cli", "sweep", "-o", str(tmp_path), "--cells", "panda", "--sizes", "2x2",
         "--seeds", "0-1", "--episodes", "2000", "--envs", "64", "--tables", "60", "--backend", "local"],
        check=False, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split()[:3] == ["run", "finished", "mean/opt"] and len(lines) == 3
    assert lines[1].split()[0] == rows[0]["run"]
    assert "sweeping 2 runs (0 already done) on this process" in result.stderr
    assert f"wrote {tmp_path / 'results.csv'}" in result.stderr
    assert _policies(tmp_path) == _policies(directory)


def test_a_sweep_trains_each_cell_with_the_learners_of_its_kind(tmp_path):
    """One arm: the Q-table and the neural learner; two arms: the neural, central and
    independent learners. A row's figures are its policy's greedy play on the sweep's tables
    against the exact makespan, recomputed here from the policy file; a second call redoes
    nothing. (The neural learner's runs: tests/learning/test_team_neural.py, where its program
    is compiled already.)"""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.learning.policy import load_team_policy
    from lvibra.learning.solvers.team_plan import exact
    from lvibra.scale.tables import evaluation_tables, table_of
    from lvibra.task.play import run
    from tests.conftest import team_for

    every = SweepSpec(cells=("panda", "panda2"), sizes=((2, 2),), learners=("tabular", "neural", "central", "independent"),
                      episodes=(2000,), steps=(25_600,), envs=(64,), tables=30)
    assert [r.id for r in every.runs()] == ["panda-2x2-e2000-a1-g1-n64-s0", "panda-2x2-neural-t25600-s0",
                                            "panda2-2x2-neural-t25600-s0", "panda2-2x2-central-e2000-s0",
                                            "panda2-2x2-independent-e2000-s0"]
    spec = SweepSpec(cells=("panda", "panda2"), sizes=((2, 2),), learners=("tabular", "central", "independent"),
                     episodes=(2000,), envs=(64,), tables=30)
    rows = run_sweep(spec, tmp_path, Runner("local"))
    by_id = {row["run"]: row for row in rows}
    assert list(by_id) == ["panda-2x2-e2000-a1-g1-n64-s0", "panda2-2x2-central-e2000-s0", "panda2-2x2-independent-e2000-s0"]
    team, cells = team_for(2, 2), evaluation_tables(2, 2, 30, 0)
    tables = [table_of(2, 2, c) for c in cells]
    best = [exact(team, t).total_s for t in tables]
    for name in ("panda2-2x2-central-e2000-s0", "panda2-2x2-independent-e2000-s0"):
        row = by_id[name]
        assert row["learner"] == name.split("-")[2] and row["q_updates"] is None and row["tables"] == 30
        learner = load_team_policy(tmp_path / row["policy"], load_shared_cell("panda2", 2, 2), team)
        learned = [run(team, t, learner, "policy") for t in tables]
        ratios = [p.total_s / b for p, b in zip(learned, best, strict=True) if p.done]
        assert row["finished"] == pytest.approx(sum(p.done for p in learned) / 30)
        assert row["ratio_mean"] == pytest.approx(np.mean(ratios)) and row["ratio_worst"] == pytest.approx(max(ratios))
    assert "learner" not in by_id["panda-2x2-e2000-a1-g1-n64-s0"]  # a Q-table's row is as it was
    csv = (tmp_path / "results.csv").read_text().splitlines()
    assert csv[0].split(",")[-2:] == ["learner", "steps"] and csv[1].endswith(",tabular,")
    counting = Counting()
    run_sweep(spec, tmp_path, Runner("local"), task=counting)
    assert counting.calls == []  # every run was done
    with pytest.raises(LvibraError, match="--cells panda2: it has several arms, and none of --learners tabular"):
        check_cells(SweepSpec(cells=("panda2",)))
    with pytest.raises(LvibraError, match="--sizes 4x4: a sweep of several arms is evaluated against the exact"):
        check_cells(SweepSpec(cells=("panda2",), sizes=((4, 4),), learners=("neural",)))
