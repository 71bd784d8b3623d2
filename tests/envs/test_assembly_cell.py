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
