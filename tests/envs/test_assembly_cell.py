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
    assert env.observation_space == gym.spaces.MultiDiscrete([6, 4, 4, 4, 4])
    assert env.action_space == gym.spaces.Discrete(6)


def test_reset_is_seeded_and_steps_cost_real_time(panda_model):
    env = AssemblyCellEnv(model=panda_model)
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    assert np.array_equal(a, b)
    obs, info = env.reset(options={"table": "PT,T;P,*"})
    assert list(obs) == [0, 3, 2, 1, 0] and list(info["action_mask"]) == [1, 1, 1, 1, 0, 0]
    obs, r, term, trunc, info = env.step(2)  # moveTo c2
    assert list(obs) == [3, 3, 2, 1, 0] and r == -panda_model.move_s[0][2]
    obs, r, term, trunc, info = env.step(4)  # assemble the P at c2
    assert list(obs) == [5, 3, 2, 0, 0] and r == -panda_model.assemble_s[2] and not term
    obs, r, term, trunc, info = env.step(5)  # clean at pack does nothing, at a cost
    assert not info["valid"] and r == -env.invalid_cost_s and list(obs) == [5, 3, 2, 0, 0]
    env.step(0)
    env.step(5)  # PT -> P
    obs, r, term, trunc, info = env.step(4)
    assert term and list(obs[1:]) == [0, 2, 0, 0]  # trash that blocks nothing may stay


def test_mask_and_step_limit_come_from_the_layout(panda_model):
    layout = panda_model.layout
    env = AssemblyCellEnv(model=panda_model)
    assert env.max_steps == layout.step_limit
    env.reset(options={"table": "P,*;*,*"})
    for location in range(layout.n_locations):
        env._location = location
        assert np.array_equal(env.action_mask(), layout.valid_mask(location).astype(np.int8))
    short = AssemblyCellEnv(model=panda_model, max_steps=2)
    short.reset(options={"table": "P,*;*,*"})
    assert short.step(1)[3] is False  # home -> c1
    _, _, term, trunc, _ = short.step(2)  # c1 -> c2: the second and last step
    assert trunc and not term


def test_bad_parameters_are_named(panda_model):
    import pytest

    from lvibra.errors import ParameterError

    with pytest.raises(ParameterError, match=r"^render_mode 'human' is not supported; use None or 'ansi'$"):
        AssemblyCellEnv(model=panda_model, render_mode="human")
    env = AssemblyCellEnv(model=panda_model, render_mode="ansi")
    env.reset(options={"table": "P,*;*,*"})
    assert env.render() == "arm at home, table P,*;*,*"
    with pytest.raises(ParameterError, match=r"^action 6 is outside Discrete\(6\)$"):
        env.step(6)
