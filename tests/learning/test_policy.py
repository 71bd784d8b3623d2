"""Policy files: byte-identical for the same run, checked against the cell they are used on."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.learning.policy import PolicyFileError, load_policy
from lvibra.learning.solve import plan_table
from lvibra.learning.train import config_for, target_for, train_policy


@pytest.fixture(scope="module")
def trained(tmp_path_factory, panda_model):
    spec = load_cell("panda")
    target = target_for(spec, panda_model, "time")
    config = config_for("time", episodes=40_000, envs=128, seed=1)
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
    assert (m.cell, m.rows, m.cols, m.reward, m.seed, m.episodes) == ("panda", 2, 2, "time", 1, 40_000)
    assert m.cell_digest == spec.digest()
    assert policy.greedy.shape == (m.n_states,) and policy.q.dtype == np.float32


def test_policy_plans_the_optimum(trained, panda_model):
    spec, a, _ = trained
    table = TableState.parse("PT,T;P,*")
    learned = plan_table(spec, panda_model, table, "policy", a)
    exact = plan_table(spec, panda_model, table, "exact")
    assert learned.done and learned.total_s == pytest.approx(exact.total_s, abs=1e-9)


def test_mismatched_grid_and_damaged_files_are_refused(trained, tmp_path):
    spec, a, _ = trained
    policy = load_policy(a)
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 3x3; train one for this grid or pass --rows 2 --cols 2"):
        policy.check_matches("panda", spec.digest(), 3, 3, "time")
    with pytest.raises(PolicyFileError, match=r"learned for cell 'panda' with other values"):
        policy.check_matches("panda", "0" * 64, 2, 2, "time")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(a.read_bytes()[:200])
    with pytest.raises(PolicyFileError, match=r"is damaged or not an lvibra npz file"):
        load_policy(bad)
    with pytest.raises(PolicyFileError, match=r"does not exist"):
        load_policy(tmp_path / "missing.npz")
