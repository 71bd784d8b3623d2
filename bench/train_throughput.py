"""Q-updates per second: the batched trainer against the plain reference loop, same MDP.

Both run the same Q-learning (time reward, Panda cell, seed 0) for a fixed number of episodes;
the figure is Q-updates per wall second, and the ratio is the speed-up of the batched trainer.

    python bench/train_throughput.py [--rows 3 --cols 3] [--envs 8192]
"""

from __future__ import annotations

import argparse
import time

from lvibra.cell.spec import load_cell
from lvibra.learning.mdp import time_mdp
from lvibra.learning.tabular.config import TIME_DEFAULTS, QConfig
from lvibra.learning.tabular.qlearning import train
from lvibra.motion.build import build_motion_model

AIM_RATIO = 30.0


def rate(mdp, config: QConfig) -> tuple[float, int, float]:
    t0 = time.perf_counter()
    state = train(mdp, config)
    seconds = time.perf_counter() - t0
    return state.updates / seconds, state.updates, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=3)
    parser.add_argument("--cols", type=int, default=3)
    parser.add_argument("--envs", type=int, default=8192)
    args = parser.parse_args()
    model = build_motion_model(load_cell("panda", args.rows, args.cols))
    mdp = time_mdp(model)
    print(f"Panda {args.rows}x{args.cols}, time reward: {mdp.n_states:,} states x {mdp.n_actions} actions")
    plain, n_plain, s_plain = rate(mdp, QConfig(**TIME_DEFAULTS, episodes=20_000, envs=1, seed=0))
    print(f"plain reference loop (1 episode at a time): {plain:12,.0f} Q-updates/s ({n_plain:,} updates in {s_plain:.2f} s)")
    fast, n_fast, s_fast = rate(mdp, QConfig(**TIME_DEFAULTS, episodes=600_000, envs=args.envs, seed=0))
    print(f"batched trainer ({args.envs} episodes at once): {fast:12,.0f} Q-updates/s ({n_fast:,} updates in {s_fast:.2f} s)")
    ratio = fast / plain
    print(f"speed-up of the batched trainer over the plain loop: {ratio:.1f}x (aim >= {AIM_RATIO:.0f}x: {'met' if ratio >= AIM_RATIO else 'MISSED'})")


if __name__ == "__main__":
    main()
