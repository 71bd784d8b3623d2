"""The learning curve of a compact-learner run (PNG, written atomically)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from lvibra.io import atomic_write_bytes
from lvibra.learning.neural.neural_policy import NeuralPolicy
from lvibra.learning.neural.neural_train import EVAL_TABLES


def plot_neural_curve(path: Path | str, policy: NeuralPolicy) -> None:
    """Greedy task time over the closed-form optimum on the held-out tables of every size the
    policy learned, mean (line) and worst (dotted), against the environment steps of the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.asarray(policy.curve["steps"])
    mean, worst = np.asarray(policy.curve["mean"]), np.asarray(policy.curve["worst"])
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    floor = 1e-3  # [%]: a table at the optimum is drawn on the floor of the log axis
    for k, size in enumerate(policy.sizes):
        line, = ax.plot(steps, np.maximum(100 * (mean[:, k] - 1), floor), lw=1.5, label=f"{size} mean")
        ax.plot(steps, np.maximum(100 * (worst[:, k] - 1), floor), lw=1, ls=":", color=line.get_color(),
                label=f"{size} worst")
    ax.axhline(0.1, color="k", ls="--", lw=1, label="0.1 % (mean aim)")
    ax.axhline(1.0, color="grey", ls="--", lw=1, label="1 % (worst aim)")
    ax.set_yscale("log")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"task time over the optimum [%], {EVAL_TABLES} held-out tables per size")
    ax.set_title(f"neural learner ({policy.architecture.value} network, double {policy.config.n_step}-step DQN), "
                 f"{policy.cell}, seed {policy.config.seed}")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
