"""Stable-Baselines3 and sb3-contrib take the registered env as it is: SB3's own env checker,
``make_vec_env`` with subprocess workers that never imported lvibra, MaskablePPO's masks."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import lvibra.envs

# torch and SB3 are imported by the tests that use them: the worker that only collects this
# file does not pay their 2 s of import.


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread():
    import torch

    torch.set_num_threads(1)  # small networks; two threads on a shared 2-core machine ran 30x slower


def test_sb3_env_checker_passes_without_a_warning(panda_model):
    from stable_baselines3.common.env_checker import check_env

    for render_mode in (None, "rgb_array", "ansi"):
        env = gym.make(lvibra.envs.ENV_ID, model=panda_model, render_mode=render_mode)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, warn=True, skip_render_check=False)
            check_env(env.unwrapped, warn=True, skip_render_check=False)


def test_make_vec_env_passes_rgb_array_and_the_time_limit(panda_model):
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(lvibra.envs.ENV_ID, n_envs=2, seed=3, env_kwargs={"model": panda_model})
    venv.reset()
    assert venv.get_attr("render_mode") == ["rgb_array", "rgb_array"]
    assert venv.get_images()[0].shape[2] == 3
    assert venv.get_attr("spec")[0].max_episode_steps == lvibra.envs.MAX_EPISODE_STEPS


SUBPROCESS_WORKERS = """
import sys
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
for method in ("spawn", "forkserver"):
    venv = make_vec_env("lvibra.envs:lvibra/AssemblyCell-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                        vec_env_kwargs={"start_method": method})
    obs = venv.reset()
    masks = venv.env_method("action_masks")
    limit = venv.get_attr("spec")[0].max_episode_steps
    venv.close()
    print(method, obs.shape, [m.dtype.name for m in masks], limit)
print("parent imported lvibra:", any(m.split(".")[0] == "lvibra" for m in sys.modules))
"""


@pytest.mark.slow
def test_subprocess_workers_make_the_env_without_importing_lvibra_first():
    out = subprocess.run([sys.executable, "-c", SUBPROCESS_WORKERS], capture_output=True, text=True,
                         check=True, timeout=300).stdout.splitlines()
    assert out == ["spawn (2, 5) ['bool', 'bool'] 100", "forkserver (2, 5) ['bool', 'bool'] 100",
                   "parent imported lvibra: False"]


@pytest.mark.slow
def test_maskable_ppo_takes_the_env_and_its_masks(panda_model):
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    env = gym.make(lvibra.envs.ENV_ID, model=panda_model)
    model = MaskablePPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    venv = model.get_env()
    assert is_masking_supported(venv)
    obs = venv.reset()
    masks = get_action_masks(venv)
    assert masks.dtype == bool and masks.tolist() == [[True, True, True, True, False, False]]
    model.learn(64)
    action, _ = model.predict(obs, action_masks=masks, deterministic=True)
    assert masks[0, int(action[0])]
    for _ in range(20):  # a masked policy never picks an action that does nothing
        obs, _, _, infos = venv.step(model.predict(obs, action_masks=get_action_masks(venv))[0])
        assert infos[0]["valid"] or "terminal_observation" in infos[0]
    assert np.array_equal(env.unwrapped.action_masks(), env.unwrapped.layout.valid_mask(env.unwrapped._location))
