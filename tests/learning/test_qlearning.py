"""Q-learning: the learned policy is optimal on the 2x2 cell, both trainers agree, runs are
reproducible bit for bit, and a resumed run equals an uninterrupted one."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.errors import StopRequested
from lvibra.learning.mdp import time_mdp
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular.batched import run_batched
from lvibra.learning.tabular.checkpoint import state_arrays, state_from_arrays
from lvibra.learning.tabular.config import TIME_DEFAULTS, QConfig
from lvibra.learning.tabular.qlearning import greedy_policy, rollout, train
from lvibra.learning.tabular.reference import run_reference
from lvibra.learning.tabular.state import TrainState


@pytest.fixture(scope="module")
def mdp(panda_model):
    return time_mdp(panda_model)


@pytest.fixture(scope="module")
def optimum(mdp):
    return value_iteration(mdp)


def starts_with_a_piece(mdp):
    return mdp.start_states(mdp.non_terminal_configs)


def assert_optimal_everywhere(mdp, optimum, q):
    starts = starts_with_a_piece(mdp)
    times, done = rollout(mdp, greedy_policy(q), starts, 100)
    assert done.all()
    np.testing.assert_allclose(times, -optimum.v[starts], atol=1e-9)


@pytest.fixture(scope="module")
def reference_run(mdp):
    config = QConfig(**TIME_DEFAULTS, episodes=30_000, envs=1, seed=4)
    return train(mdp, config)


@pytest.fixture(scope="module")
def batched_run(mdp):
    config = QConfig(**TIME_DEFAULTS, episodes=120_000, envs=256, seed=4)
    return train(mdp, config)


@pytest.mark.slow
def test_reference_policy_is_optimal_on_every_start_table(mdp, optimum, reference_run):
    assert_optimal_everywhere(mdp, optimum, reference_run.q)


def test_batched_policy_is_optimal_and_the_same_as_the_reference(mdp, optimum, reference_run, batched_run):
    assert_optimal_everywhere(mdp, optimum, batched_run.q)
    starts = starts_with_a_piece(mdp)
    a, b = greedy_policy(reference_run.q)[starts], greedy_policy(batched_run.q)[starts]
    # Where the optimal first action is unique, both choose it.
    best = optimum.q[starts]
    unique = (np.isclose(best, best.max(axis=1, keepdims=True), atol=1e-9)).sum(axis=1) == 1
    assert unique.mean() > 0.5
    assert np.array_equal(a[unique], b[unique])


def test_batched_updates_equal_sequential_updates_for_shared_pairs():
    # k updates of one (s, a) with the same target T and alpha = 1/(1 + visits).
    rng = np.random.default_rng(0)
    for _ in range(50):
        q0, target, v0, k = rng.normal(), rng.normal(), int(rng.integers(0, 20)), int(rng.integers(1, 10))
        q, v = q0, v0
        for _ in range(k):
            v += 1
            q += (target - q) / (1 + v)
        closed = target - (target - q0) * (v0 + 1) / (v0 + k + 1)
        assert closed == pytest.approx(q, abs=1e-12)


def test_paper_alpha_is_one_over_one_plus_visits():
    from lvibra.learning.mdp import paper_mdp

    mdp = paper_mdp(2)
    config = QConfig(episodes=1, gamma=0.9, alpha=0.0, seed=0, random_location=True, max_steps=1)
    seen = []
    state = TrainState.fresh(mdp, config)
    run_reference(mdp, config, state, on_update=lambda st, s, a: seen.append((s, a, st.q[s, a], st.visits[s, a])))
    (s, a, q, visits), = seen
    r = mdp.reward[s, a]
    target = r if mdp.terminal[mdp.next_state[s, a]] else r + 0.9 * 0.0
    assert visits == 1 and q == pytest.approx(target / 2)  # alpha = 1/(1 + 1)


@pytest.mark.parametrize("envs", [1, 64])
def test_same_seed_same_table_bit_for_bit(mdp, envs):
    config = QConfig(**TIME_DEFAULTS, episodes=3_000, envs=envs, seed=9)
    a, b = train(mdp, config), train(mdp, config)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.visits, b.visits) and a.updates == b.updates
    c = train(mdp, QConfig(**TIME_DEFAULTS, episodes=3_000, envs=envs, seed=10))
    assert not np.array_equal(a.q, c.q)


@pytest.mark.parametrize("envs", [1, 64])
def test_resume_from_any_boundary_equals_an_uninterrupted_run(mdp, envs):
    config = QConfig(**TIME_DEFAULTS, episodes=4_000, envs=envs, seed=2)
    whole = train(mdp, config)
    calls = {"n": 0}

    def stop_after_some():
        calls["n"] += 1
        return calls["n"] == (1500 if envs == 1 else 1)

    state = TrainState.fresh(mdp, config)
    runner = run_reference if envs == 1 else run_batched
    with pytest.raises(StopRequested):
        runner(mdp, config, state, should_stop=stop_after_some)
    assert 0 < state.started < config.episodes
    # Through the checkpoint format, as a real interrupted run would.
    resumed = state_from_arrays({k: np.array(v) for k, v in state_arrays(state).items()})
    runner(mdp, config, resumed)
    assert np.array_equal(resumed.q, whole.q) and np.array_equal(resumed.visits, whole.visits)
    for a, b in zip(resumed.curve.points(), whole.curve.points(), strict=True):
        assert np.array_equal(a, b)


def test_rollout_defaults_to_the_layouts_step_limit(mdp, optimum):
    starts = starts_with_a_piece(mdp)
    policy = optimum.greedy()
    assert all(np.array_equal(a, b) for a, b in zip(rollout(mdp, policy, starts),
                                                     rollout(mdp, policy, starts, mdp.layout.step_limit), strict=True))
    # A policy that never acts runs into the limit and does not finish.
    shuttle = np.where(mdp.valid[:, 0], 0, 1)
    _, done = rollout(mdp, shuttle, starts)
    assert not done.any()
