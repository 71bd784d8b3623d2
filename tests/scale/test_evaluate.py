"""lvibra evaluate: the same figures on Ray, on the pool and in this process, with any number of
workers and when a worker dies; the figures against the MDP's own rollout and value iteration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.io import dumps_json
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular.qlearning import rollout
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.scale.evaluate import evaluate_policy
from lvibra.scale.runner import Runner, WorkerLost
from lvibra.scale.tables import evaluation_tables, table_of
from tests.cli import launched
from tests.cli import lvibra as run
from tests.conftest import model_for
from tests.scale.killing import KillingRunner

pytestmark = pytest.mark.slow  # Ray, the pool and training runs

CHUNK = 50
"""240 tables of 2x2 in 5 chunks."""


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    """A 2x2 policy trained briefly: not optimal everywhere, so the figures have something to say."""
    spec = load_cell("panda", 2, 2)
    target = target_for(spec, model_for("panda", 2, 2), "time")
    path = tmp_path_factory.mktemp("policy") / "p.npz"
    train_policy(target, target.config(episodes=300, envs=1, seed=3), path)
    return path


@pytest.fixture(scope="module")
def reference(policy_file):
    return evaluate_policy("panda", 2, 2, policy_file, "all", runner=Runner("local"), chunk=CHUNK)


def test_figures_match_the_mdp_rollout_and_value_iteration(reference, policy_file):
    from lvibra.learning.policy import load_policy

    model = model_for("panda", 2, 2)
    mdp = target_for(load_cell("panda", 2, 2), model, "time").mdp
    cells = evaluation_tables(2, 2, "all")
    assert len(cells) == 240 and np.array_equal(reference.cells, cells)
    codes = (cells.astype(np.int64) * 4 ** np.arange(4)).sum(axis=1)
    starts = mdp.start_states(codes)
    np.testing.assert_allclose(reference.optimum_s, -value_iteration(mdp).v[starts], rtol=0, atol=1e-9)
    times, done = rollout(mdp, load_policy(policy_file).learner.greedy, starts)
    assert np.array_equal(reference.finished, done)
    np.testing.assert_allclose(reference.learned_s[done], times[done], rtol=0, atol=1e-9)
    summary = reference.summary()
    assert summary["tables"] == 240 and summary["finished"] == int(done.sum())
    assert summary["mean_ratio"] >= 1.0 and summary["optimal"] < 240  # a brief run is not optimal everywhere


@pytest.mark.parametrize("backend, workers", [("pool", 1), ("pool", 2)])
def test_the_pool_gives_the_same_bytes(reference, policy_file, backend, workers):
    got = evaluate_policy("panda", 2, 2, policy_file, "all", runner=Runner(backend, workers), chunk=CHUNK)
    assert got.csv() == reference.csv() and got.summary() == reference.summary()


def test_ray_gives_the_same_bytes(ray_local, reference, policy_file):
    got = evaluate_policy("panda", 2, 2, policy_file, "all", runner=Runner("ray"), chunk=CHUNK)
    assert got.csv() == reference.csv()
    assert ray_local.is_initialized()  # a Ray it did not start is left running


@pytest.mark.parametrize("backend", ["pool", "ray"])
def test_a_killed_worker_changes_nothing(request, tmp_path, reference, policy_file, backend):
    if backend == "ray":
        request.getfixturevalue("ray_local")
    marker = tmp_path / "killed"
    got = evaluate_policy("panda", 2, 2, policy_file, "all", runner=KillingRunner(backend, 2, marker=marker),
                          chunk=CHUNK)
    assert marker.exists()  # a worker did die
    assert got.csv() == reference.csv()


def test_a_worker_that_keeps_dying_is_one_clear_error(tmp_path, policy_file):
    class Always(KillingRunner):
        def map(self, fn, shared, chunks, progress=None, started=None):
            return Runner.map(self, _die, shared, chunks, progress, started)

    with pytest.raises(WorkerLost, match="died 2 times"):
        evaluate_policy("panda", 2, 2, policy_file, 20, runner=Always("pool", 1, retries=1, marker=tmp_path / "m"))


def _die(shared, chunk):
    import os

    os._exit(9)


def test_seeded_tables_do_not_depend_on_the_chunks(policy_file):
    a = evaluate_policy("panda", 2, 2, policy_file, 30, seed=5, runner=Runner("local"), chunk=7)
    b = evaluate_policy("panda", 2, 2, policy_file, 30, seed=5, runner=Runner("local"), chunk=30)
    c = evaluate_policy("panda", 2, 2, policy_file, 30, seed=6, runner=Runner("local"), chunk=30)
    assert a.csv() == b.csv() != c.csv()
    assert len(a.cells) == 30


def test_cli_evaluate(tmp_path, policy_file, reference):
    out = tmp_path / "tables.csv"
    result = run("evaluate", str(policy_file), "--backend", "pool", "--workers", "2", "--chunk", str(CHUNK),
                 "-o", str(out), "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == json.loads(dumps_json(reference.summary()))
    assert out.read_text() == reference.csv()
    assert "chunks run on a pool of 2 processes" in result.stderr


@pytest.mark.parametrize("args, message", [
    (["--tables", "0"], "--tables must be 'all' or a count in [1, 10,000,000], not 0"),
    (["--tables", "99999999999"], "--tables must be 'all' or a count in [1, 10,000,000], not 99999999999"),
    (["--tables", "5", "--seed", "-1", "--backend", "local"], "--seed must be a whole number >= 0, not -1"),
    (["--backend", "ray", "--address", "127.0.0.1:1"], "cannot reach the Ray cluster at 127.0.0.1:1"),
    (["--tables", "many"], "--tables must be 'all' or a count of tables, not 'many'"),
    (["--backend", "spark"], "--backend must be one of auto, ray, pool, local, not 'spark'"),
    (["--workers", "0"], "--workers must be a whole number >= 1, not 0"),
    (["--backend", "pool", "--address", "auto"], "--address is a Ray cluster's; the pool backend runs on this machine"),
    (["--rows", "3", "--cols", "3", "--backend", "local"], "the policy was learned on a 2x2 grid, not 3x3"),
    (["--chunk", "0", "--backend", "local"], "--chunk must be a whole number of tables >= 1, not 0"),
    (["-o", "x.json"], "-o x.json: use a .csv name"),
])
def test_cli_evaluate_refuses_bad_input_in_one_line(policy_file, args, message):
    # A Ray cluster that cannot be reached is tried only where no Ray runs yet: in a fresh
    # process (the suite's own Ray runs in this one).
    command = launched if "--address" in args and "ray" in args else run
    result = command("evaluate", str(policy_file), *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert message in lines[-1] and "Traceback" not in result.stderr, result.stderr


def test_a_two_arm_policy_against_the_exact_makespan(tmp_path):
    from lvibra.cell.shared import load_shared_cell
    from lvibra.learning.policy import load_team_policy
    from lvibra.learning.solvers.team_plan import greedy
    from lvibra.task.play import run
    from tests.conftest import team_for

    policy = tmp_path / "team.npz"
    result = run_cli_train(policy)
    assert result.returncode == 0, result.stderr
    a = evaluate_policy("panda2", 2, 2, policy, 24, seed=1, runner=Runner("local"), chunk=5)
    b = evaluate_policy("panda2", 2, 2, policy, 24, seed=1, runner=Runner("pool", 2), chunk=5)
    assert a.csv() == b.csv()
    team = team_for(2, 2)
    learner = load_team_policy(policy, load_shared_cell("panda2", 2, 2), team)
    for cells, learned, optimum in zip(a.cells, a.learned_s, a.optimum_s, strict=True):
        table = table_of(2, 2, cells)
        assert learned == run(team, table, learner, "policy").total_s
        assert optimum <= learned + 1e-9 and optimum <= run(team, table, greedy, "greedy").total_s + 1e-9
    assert a.summary()["mean_ratio"] >= 1.0


def run_cli_train(policy):
    return run("train", "--cell", "panda2", "--rows", "2", "--cols", "2", "--episodes", "3000", "-o", str(policy))
