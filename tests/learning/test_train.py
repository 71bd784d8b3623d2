"""Training a policy file: progress snapshots, the run's identity in checkpoints, resuming."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.errors import ParameterError, PolicyFileError
from lvibra.io import read_npz
from lvibra.learning.identity import RunIdentity
from lvibra.learning.modes import Reward
from lvibra.learning.tabular.checkpoint import (
    checkpoint_path,
    load_checkpoint,
    save_checkpoint,
    state_arrays,
)
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.progress import RECENT_EPISODES, TrainingProgress
from lvibra.learning.tabular.qlearning import train
from lvibra.learning.tabular.state import TrainState
from lvibra.learning.tabular.train import target_for, train_policy


@pytest.fixture(scope="module")
def target(panda_model):
    return target_for(load_cell("panda"), panda_model, "time")


def test_target_records_the_identity_and_sizes_the_run(target, panda_model):
    spec = load_cell("panda")
    assert target.identity == RunIdentity.of(spec, Reward.TIME) == RunIdentity.of(spec, "time", "text")
    assert target.identity.shaping == "" and target.mdp.n_states == 1536
    config = target.config(seed=3)
    assert (config.episodes, config.envs, config.seed) == (50_000, 256, 3)
    paper = target_for(spec, panda_model, "paper", "text")
    assert paper.identity.shaping == "text" and paper.mdp.n_states == 4 * 4**4
    with pytest.raises(ParameterError, match=r"^reward 'money' is unknown; use one of: time, paper$"):
        target_for(spec, panda_model, "money")


def test_identity_round_trips_through_its_dict():
    identity = RunIdentity("panda", "ab" * 32, 2, 3, "paper", "text")
    assert RunIdentity.from_dict(identity.to_dict()) == identity
    assert identity.layout.n_locations == 6 and not identity.layout.stations
    assert identity.differences(identity.to_dict()) == []
    assert identity.differences({**identity.to_dict(), "rows": 3, "cell": "other"}) == [("rows", 3, 2)]


def test_progress_snapshots_say_where_the_run_is(target, tmp_path):
    config = target.config(episodes=6_000, envs=64, seed=2)
    seen: list[TrainingProgress] = []
    _, state = train_policy(target, config, tmp_path / "p.npz", progress=seen.append)
    assert seen and all(isinstance(p, TrainingProgress) for p in seen)
    last = seen[-1]
    assert (last.finished, last.started, last.episodes, last.updates) == (6_000, 6_000, 6_000, state.updates)
    assert last.epsilon == config.epsilon_at(6_000)
    points = state.curve.points()
    assert last.recent == min(RECENT_EPISODES, len(points.ret))
    assert last.recent_mean == pytest.approx(-points.ret[-RECENT_EPISODES:].mean())
    assert last.recent_done == pytest.approx(points.done[-RECENT_EPISODES:].mean())
    assert last.measure == "task time" and last.mean_text() == f"{last.recent_mean:.3f} s"
    empty = TrainingProgress.of(TrainState.fresh(target.mdp, config), config, "paper")
    assert empty.recent == 0 and empty.recent_mean is None and empty.mean_text() == "-" and empty.measure == "return"


def test_resume_needs_a_checkpoint(target, tmp_path):
    with pytest.raises(ParameterError, match=r"^resume finds no checkpoint at .*p\.npz\.checkpoint\.npz; train afresh without it$"):
        train_policy(target, QConfig(episodes=10), tmp_path / "p.npz", resume=True)


def test_a_checkpoint_resumes_only_its_own_run(target, tmp_path):
    config = QConfig(episodes=500, envs=16, seed=1)
    state = train(target.mdp, config)
    path = checkpoint_path(tmp_path / "p.npz")
    assert path.name == "p.npz.checkpoint.npz"
    save_checkpoint(path, target.identity, config, state)
    loaded = load_checkpoint(path, target.identity, config, target.mdp)
    assert np.array_equal(loaded.q, state.q) and loaded.started == state.started
    other = RunIdentity(target.identity.cell, target.identity.cell_digest, 3, 3, "time")
    with pytest.raises(PolicyFileError, match=r"is for rows = 2, this run has 3; resume with the options"):
        load_checkpoint(path, other, config, target.mdp)
    with pytest.raises(PolicyFileError, match=r"was written with seed = 1, this run has 2"):
        load_checkpoint(path, target.identity, QConfig(episodes=500, envs=16, seed=2), target.mdp)
    # checkpoint_every may change between the two runs.
    load_checkpoint(path, target.identity, QConfig(episodes=500, envs=16, seed=1, checkpoint_every=5.0), target.mdp)


def test_a_checkpoint_of_the_old_format_still_loads(target, tmp_path):
    from lvibra.io import atomic_write_bytes, deterministic_npz

    config = QConfig(episodes=500, envs=16, seed=1)
    state = train(target.mdp, config)
    arrays = state_arrays(state)
    old = {k: v for k, v in target.identity.to_dict().items() if k != "cell"}  # v0.1.0 wrote no cell name
    arrays["identity"] = np.array(json.dumps({**old, "config": json.loads(config.to_json())}, sort_keys=True))
    path = tmp_path / "old.npz"
    atomic_write_bytes(path, deterministic_npz(arrays))
    assert "cell" not in json.loads(str(read_npz(path)["identity"]))
    assert load_checkpoint(path, target.identity, config, target.mdp).updates == state.updates
