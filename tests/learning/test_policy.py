"""Policy files: byte-identical for the same run, checked against the cell they are used on,
and usable directly as a controller."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.errors import PolicyFileError
from lvibra.io import deterministic_npz
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import time_mdp
from lvibra.learning.modes import Reward
from lvibra.learning.plan import run_controller
from lvibra.learning.policy import load_policy
from lvibra.learning.solve import plan_table, policy_controller
from lvibra.learning.train import target_for, train_policy
from tests.conftest import model_for


@pytest.fixture(scope="module")
def trained(tmp_path_factory, panda_model):
    spec = load_cell("panda")
    target = target_for(spec, panda_model, "time")
    config = target.config(episodes=40_000, envs=128, seed=1)
    folder = tmp_path_factory.mktemp("policy")
    a, b = folder / "a.npz", folder / "b.npz"
    train_policy(target, config, a)
    train_policy(target, config, b)
    return spec, a, b


def test_same_seed_same_policy_file_byte_for_byte(trained):
    _, a, b = trained
    assert a.read_bytes() == b.read_bytes()
    assert not a.with_name(a.name + ".checkpoint.npz").exists()  # removed when finished


def test_policy_round_trip_and_metadata(trained):
    spec, a, _ = trained
    policy = load_policy(a)
    m = policy.meta
    assert m.identity == RunIdentity.of(spec, "time")
    assert (m.identity.cell, m.identity.rows, m.identity.cols, m.identity.reward, m.seed, m.episodes) == (
        "panda", 2, 2, Reward.TIME, 1, 40_000)
    assert m.identity.cell_digest == spec.digest()
    assert policy.greedy.shape == (m.n_states,) and policy.q.dtype == np.float32


def test_the_file_keeps_the_flat_metadata_keys(trained):
    from lvibra.io import read_npz

    _, a, _ = trained
    meta = json.loads(str(read_npz(a)["meta"]))
    assert set(meta) == {"cell", "cell_digest", "rows", "cols", "reward", "shaping", "gamma", "alpha", "seed",
                         "episodes", "envs", "lvibra_version", "n_states", "n_actions", "format"}
    assert (meta["reward"], meta["shaping"]) == ("time", "")


def test_policy_plans_the_optimum(trained, panda_model):
    spec, a, _ = trained
    table = TableState.parse("PT,T;P,*")
    learned = plan_table(spec, panda_model, table, "policy", a)
    exact = plan_table(spec, panda_model, table, "exact")
    assert learned.done and learned.total_s == pytest.approx(exact.total_s, abs=1e-9)


def test_a_loaded_policy_is_a_controller(trained, panda_model):
    spec, a, _ = trained
    policy = policy_controller(spec, panda_model, a)
    mdp = time_mdp(panda_model)
    for s in range(0, mdp.n_states, 5):
        location, table = mdp.decode(s)
        assert policy.act(location, table) == policy(location, table) == policy.greedy[s]
    table = TableState.parse("PT,T;P,PT")
    assert run_controller(panda_model, table, policy, "policy").to_dict() == \
        plan_table(spec, panda_model, table, "policy", a).to_dict()


def test_mismatched_grid_and_damaged_files_are_refused(trained, tmp_path):
    spec, a, _ = trained
    policy = load_policy(a)
    identity = RunIdentity.of(spec, "time")
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 3x3; train one for this grid or use it with rows = 2, cols = 2$"):
        policy.check_matches(RunIdentity(identity.cell, identity.cell_digest, 3, 3, "time"))
    with pytest.raises(PolicyFileError, match=r"learned for cell 'panda' with other values"):
        policy.check_matches(RunIdentity("panda", "0" * 64, 2, 2, "time"))
    with pytest.raises(PolicyFileError, match=r"learned with the 'time' reward, not 'paper'"):
        policy.check_matches(RunIdentity.of(spec, "paper"))
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 3x3"):
        policy_controller(load_cell("panda", 3, 3), model_for("panda", 3, 3), a)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(a.read_bytes()[:200])
    with pytest.raises(PolicyFileError, match=r"is damaged or not an lvibra npz file"):
        load_policy(bad)
    with pytest.raises(PolicyFileError, match=r"does not exist"):
        load_policy(tmp_path / "missing.npz")
    unknown = tmp_path / "unknown.npz"
    meta = {"cell": "panda", "cell_digest": "x", "rows": 2, "cols": 2, "reward": "money", "shaping": ""}
    unknown.write_bytes(deterministic_npz({"meta": np.array(json.dumps(meta)), "greedy": np.zeros(1), "q": np.zeros(1)}))
    with pytest.raises(PolicyFileError, match=r"is not an lvibra policy \(reward 'money' is unknown"):
        load_policy(unknown)
