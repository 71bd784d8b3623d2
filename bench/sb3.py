"""Stable-Baselines3 on the registered env: MaskablePPO (sb3-contrib) and DQN train on the
Panda 2x2 cell (``lvibra/AssemblyCell-v0``, random start tables, the registered TimeLimit) and
their greedy plans are compared on seeded random start tables with the closed-form optimum
(exact for one arm), beside lvibra's own tabular Q-learning trained in the same run.

    python bench/sb3.py [--tables 20] [--ppo-steps 200000] [--dqn-steps 200000] [--seed 0]

Figures: task time / optimum per table (mean, worst), tables solved optimally, tables not
finished within the TimeLimit; training wall time [s] and environment steps.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from sb3_contrib import MaskablePPO
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env

from lvibra.cell.spec import load_cell
from lvibra.cell.table import Content, TableState
from lvibra.envs import ENV_ID, MAX_EPISODE_STEPS
from lvibra.learning.solvers.closed_form import closed_form_plan
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.motion.build import build_motion_model

PPO_SETTINGS = {"n_steps": 256, "batch_size": 512, "n_epochs": 10, "learning_rate": 1e-3, "gamma": 1.0,
                "gae_lambda": 0.95, "ent_coef": 0.003, "policy_kwargs": {"net_arch": [128, 128]}}
"""MaskablePPO over 8 environments (2048 steps a rollout)."""
DQN_SETTINGS = {"learning_rate": 5e-4, "buffer_size": 100_000, "learning_starts": 2_000, "batch_size": 128,
                "gamma": 1.0, "train_freq": 4, "gradient_steps": 1, "target_update_interval": 2_000,
                "exploration_fraction": 0.4, "exploration_final_eps": 0.02, "policy_kwargs": {"net_arch": [128, 128]}}
"""DQN over 4 environments; no masks: an action that does nothing costs the cell's longest."""


def random_tables(rows: int, cols: int, count: int, seed: int) -> list[TableState]:
    """``count`` seeded random tables with at least one piece."""
    rng, tables = np.random.default_rng(seed), []
    while len(tables) < count:
        table = TableState.decode(int(rng.integers(4 ** (rows * cols))), rows, cols)
        if not table.done:
            tables.append(table)
    return tables


def task_time(act, env: gym.Env, table: TableState) -> float:
    """Seconds of the greedy plan of ``act(obs, mask) -> action`` from home over ``table``
    (inf when the TimeLimit cuts it off)."""
    obs, _ = env.reset(options={"table": str(table)})
    total = 0.0
    while True:
        obs, reward, terminated, truncated, _ = env.step(act(obs, env.unwrapped.action_masks()))
        total -= reward
        if terminated:
            return total
        if truncated:
            return float("inf")


def report(name: str, times: list[float], optimum: list[float], train_s: float, note: str) -> None:
    ratio = np.array(times) / np.array(optimum)
    done = np.isfinite(ratio)
    print(f"  {name:<22} task time / optimum: mean {np.mean(ratio):.4f}  worst {np.max(ratio):.4f}  "
          f"optimal on {np.sum(np.isclose(times, optimum, rtol=0, atol=1e-9))}/{len(ratio)}  "
          f"unfinished {np.sum(~done)}  training {train_s:.1f} s ({note})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=20)
    parser.add_argument("--ppo-steps", type=int, default=200_000)
    parser.add_argument("--dqn-steps", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    # One thread: these networks are small, and on a shared 2-core machine two threads ran
    # MaskablePPO 30x slower than one.
    torch.set_num_threads(1)
    start = time.perf_counter()

    spec = load_cell("panda")
    model = build_motion_model(spec)
    rows, cols = model.rows, model.cols
    tables = random_tables(rows, cols, args.tables, seed=2026)
    optimum = [closed_form_plan(model, t).total_s for t in tables]
    env = gym.make(ENV_ID, model=model)
    print(f"Panda {rows}x{cols}, {ENV_ID} (TimeLimit {MAX_EPISODE_STEPS} steps, reward -duration [s]); "
          f"{args.tables} seeded random start tables, optimum in closed form: mean {np.mean(optimum):.3f} s")

    t0 = time.perf_counter()
    ppo = MaskablePPO("MlpPolicy", make_vec_env(ENV_ID, n_envs=8, seed=args.seed, env_kwargs={"model": model}),
                      seed=args.seed, device="cpu", **PPO_SETTINGS)
    ppo.learn(args.ppo_steps)
    ppo_s = time.perf_counter() - t0
    times = [task_time(lambda o, m: int(ppo.predict(o, action_masks=m, deterministic=True)[0]), env, t)
             for t in tables]
    report("MaskablePPO", times, optimum, ppo_s, f"{args.ppo_steps:,} env steps, {PPO_SETTINGS}")

    t0 = time.perf_counter()
    dqn = DQN("MlpPolicy", make_vec_env(ENV_ID, n_envs=4, seed=args.seed, env_kwargs={"model": model}),
              seed=args.seed, device="cpu", **DQN_SETTINGS)
    dqn.learn(args.dqn_steps)
    dqn_s = time.perf_counter() - t0
    times = [task_time(lambda o, m: int(dqn.predict(o, deterministic=True)[0]), env, t) for t in tables]
    report("DQN", times, optimum, dqn_s, f"{args.dqn_steps:,} env steps, {DQN_SETTINGS}")

    target = target_for(spec, model, "time")
    config = target.config(seed=args.seed)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        policy, state = train_policy(target, config, Path(tmp) / "p.npz")
    q_s = time.perf_counter() - t0
    times = [task_time(lambda o, m: policy.learner.act(int(o[0]), table_of(o, rows, cols)), env, t) for t in tables]
    report("peer: tabular Q (lvibra)", times, optimum, q_s,
           f"{config.episodes:,} episodes x {config.envs} parallel, {state.updates:,} Q-updates")
    print(f"  wall time {time.perf_counter() - start:.0f} s (torch {torch.__version__}, 1 thread)")


def table_of(obs: np.ndarray, rows: int, cols: int) -> TableState:
    """The table an observation shows (the contents after the location)."""
    return TableState(rows, cols, tuple(Content(int(c)) for c in obs[1:]))


if __name__ == "__main__":
    main()
