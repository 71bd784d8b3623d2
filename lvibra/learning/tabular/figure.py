"""The learning-curve figure of a training run (PNG, written atomically)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from lvibra.io import atomic_write_bytes
from lvibra.learning.modes import Reward
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.state import TrainState
from lvibra.learning.tabular.train import TrainTarget

EXACT_CURVE_LIMIT = 40_000_000
"""The curve compares with the exact optimum when the MDP has at most this many state-action
pairs (value iteration's tables take about 26 bytes per pair)."""


def smoothed(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` values (shorter at the start)."""
    if len(values) == 0:
        return values
    c = np.cumsum(np.concatenate([[0.0], values]))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def curve_optimum(target: TrainTarget) -> np.ndarray | None:
    """(S,) the exact optimal state values to compare the curve with: for the time reward on an
    MDP of at most :data:`EXACT_CURVE_LIMIT` state-action pairs, else None."""
    mdp = target.mdp
    if target.identity.reward is not Reward.TIME or mdp.n_states * mdp.n_actions > EXACT_CURVE_LIMIT:
        return None
    return value_iteration(mdp).v


def plot_curve(path: Path | str, state: TrainState, config: QConfig, target: TrainTarget) -> None:
    """Task time per episode as a ratio to the exact optimum of its start table where
    :func:`curve_optimum` gives one, else in seconds (time reward); the return and epsilon
    (paper reward)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reward = target.identity.reward
    optimal_v = curve_optimum(target)
    episode, ret, done, start = state.curve.points()
    window = max(1, len(episode) // 200)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    if reward is Reward.TIME:
        if optimal_v is not None:
            ratio = -ret / -optimal_v[start]
            ax.plot(episode, smoothed(ratio, window), lw=1.2, label=f"task time / exact optimum, mean of {window} episodes")
            ax.axhline(1.0, color="k", ls="--", lw=1, label="exact optimum")
            ax.set_ylabel("task time / optimum of the same start table")
            ax.set_yscale("log")
        else:
            ax.plot(episode, smoothed(-ret, window), lw=1.2, label=f"task time, mean of {window} episodes")
            ax.set_ylabel("task execution time [s]")
        ax2 = ax.twinx()
        ax2.plot(episode, smoothed(done.astype(float), window), color="tab:green", lw=0.8, alpha=0.7,
                 label="episodes finished")
        ax2.set_ylim(0, 1.05)
        ax2.set_ylabel("share of episodes that finish")
    else:
        ax.plot(episode, smoothed(ret, window), lw=1.2, label=f"return, mean of {window} episodes")
        ax.set_ylabel("return (paper's +-1 rewards)")
        ax2 = ax.twinx()
        ax2.plot(episode, config.epsilon_at(episode), color="tab:orange", lw=0.8, label="exploration rate")
        ax2.set_ylabel("epsilon")
    ax.set_xlabel("episode")
    ax.set_title(f"Q-learning, {reward.value} reward, {config.episodes} episodes, {config.envs} parallel")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
