"""The Gymnasium environment passes Gymnasium's own checker and follows the cell semantics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import lvibra.envs
from lvibra.envs import AssemblyCellEnv


def test_registered_and_passes_check_env(panda_model):
    assert lvibra.envs.ENV_ID == "lvibra/AssemblyCell-v0"
    env = gym.make("lvibra/AssemblyCell-v0", model=panda_model)
    check_env(env.unwrapped, skip_render_check=False)
    check_env(gym.make("lvibra/AssemblyCell-v0", model=panda_model, render_mode="rgb_array").unwrapped,
              skip_render_check=False)
    assert env.observation_space == gym.spaces.MultiDiscrete([6, 4, 4, 4, 4])
    assert env.action_space == gym.spaces.Discrete(6)


def test_reset_is_seeded_and_steps_cost_real_time(panda_model):
    env = AssemblyCellEnv(model=panda_model)
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    assert np.array_equal(a, b)
    obs, info = env.reset(options={"table": "PT,T;P,*"})
    assert list(obs) == [0, 3, 2, 1, 0] and list(info["action_mask"]) == [1, 1, 1, 1, 0, 0]
    obs, r, term, _trunc, info = env.step(2)  # moveTo c2
    assert list(obs) == [3, 3, 2, 1, 0] and r == -panda_model.move_s[0][2]
    obs, r, term, _trunc, info = env.step(4)  # assemble the P at c2
    assert list(obs) == [5, 3, 2, 0, 0] and r == -panda_model.assemble_s[2] and not term
    obs, r, term, _trunc, info = env.step(5)  # clean at pack does nothing, at a cost
    assert not info["valid"] and r == -env.invalid_cost_s and list(obs) == [5, 3, 2, 0, 0]
    env.step(0)
    env.step(5)  # PT -> P
    obs, r, term, _trunc, info = env.step(4)
    assert term and list(obs[1:]) == [0, 2, 0, 0]  # trash that blocks nothing may stay


def test_masks_come_from_the_layout(panda_model):
    layout = panda_model.layout
    env = AssemblyCellEnv(model=panda_model)
    env.reset(options={"table": "P,*;*,*"})
    for location in range(layout.n_locations):
        env._location = location
        assert env.action_masks().dtype == bool and np.array_equal(env.action_masks(), layout.valid_mask(location))
        assert env.action_mask().dtype == np.int8 and np.array_equal(env.action_mask(), env.action_masks())


def _dawdle(env, steps: int) -> list[bool]:
    """Move back and forth between c0 and c1 for ``steps`` steps; each step's truncated flag."""
    env.reset(options={"table": "P,*;*,*"})
    return [env.step(k % 2)[3] for k in range(steps)]


def test_the_class_never_truncates_the_registered_id_does_at_its_limit(panda_model):
    assert not any(_dawdle(AssemblyCellEnv(model=panda_model), 300))
    env = gym.make(lvibra.envs.ENV_ID, model=panda_model)
    assert env.spec.max_episode_steps == lvibra.envs.MAX_EPISODE_STEPS == 100
    flags = _dawdle(env, lvibra.envs.MAX_EPISODE_STEPS)
    assert flags[-1] and not any(flags[:-1])
    short = gym.make(lvibra.envs.ENV_ID, model=panda_model, max_episode_steps=3)
    assert _dawdle(short, 3) == [False, False, True]


def test_the_registered_limit_leaves_nothing_to_gain_by_dawdling(panda_model):
    """Any K >= min_time_limit steps cost more than the slowest optimal task; K - 1 may not."""
    from lvibra.cell.table import TableState
    from lvibra.learning.solvers.closed_form import closed_form_plan

    env = AssemblyCellEnv(model=panda_model)
    slowest = closed_form_plan(panda_model, TableState.parse("PT,PT;PT,PT")).total_s
    valid = panda_model.layout.valid_masks()[:, :4]  # the moves that go somewhere
    m = panda_model
    cheapest = min(np.min(m.move_s[valid]), np.min(m.assemble_s), np.min(m.assemble_fail_s), np.min(m.clean_s))
    k = env.min_time_limit
    assert k * cheapest > slowest >= (k - 1) * cheapest and k == 77
    assert k <= lvibra.envs.MAX_EPISODE_STEPS


def test_bad_parameters_are_named(panda_model):
    import pytest

    from lvibra.errors import ParameterError

    with pytest.raises(ParameterError, match=r"^render_mode 'human' is not supported; use None, 'ansi', 'rgb_array'$"):
        AssemblyCellEnv(model=panda_model, render_mode="human")
    env = AssemblyCellEnv(model=panda_model, render_mode="ansi")
    env.reset(options={"table": "P,*;*,*"})
    assert env.render() == "arm at home, table P,*;*,*"
    with pytest.raises(ParameterError, match=r"^action 6 is outside Discrete\(6\)$"):
        env.step(6)
