"""Tabular Q-learning as the paper states it (section 4): the entry point and greedy rollouts.

* :func:`lvibra.learning.tabular.reference.run_reference` is the readable loop: one episode at a time,
  one update at a time.
* :func:`lvibra.learning.tabular.batched.run_batched` is the same algorithm over a batch of parallel
  episodes sharing one Q-table, in numpy.

:func:`train` picks one (``config.envs``), checkpoints at clean boundaries, and stops on
request. The training state (:class:`TrainState`) resumes to the same result as an
uninterrupted run, bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from lvibra.errors import StopRequested
from lvibra.learning.mdp import CellMDP
from lvibra.learning.modes import Reward
from lvibra.learning.tabular.batched import run_batched
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.reference import Progress, StopCheck, never_stop, run_reference
from lvibra.learning.tabular.state import TrainState


def train(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState | None = None,
    progress: Progress | None = None,
    should_stop: StopCheck = never_stop,
    checkpoint: Callable[[TrainState], None] | None = None,
) -> TrainState:
    """Train to ``config.episodes``, from ``state`` when resuming.

    ``checkpoint`` is called at clean boundaries every ``config.checkpoint_every`` seconds and
    when ``should_stop`` becomes true (then :class:`StopRequested` is raised after the
    checkpoint, carrying the state).
    """
    state = state or TrainState.fresh(mdp, config)
    last = [time.monotonic(), 0.0]  # when the last checkpoint ended, how long it took

    def stop_now() -> bool:
        if should_stop():
            if checkpoint is not None:
                checkpoint(state)
            return True
        # At most every checkpoint_every seconds, and never more than a tenth of the time.
        wait = max(config.checkpoint_every, 10 * last[1])
        if checkpoint is not None and time.monotonic() - last[0] >= wait:
            t0 = time.monotonic()
            checkpoint(state)
            last[:] = [time.monotonic(), time.monotonic() - t0]
        return False

    runner = run_reference if config.envs == 1 else run_batched
    try:
        return runner(mdp, config, state, progress, stop_now)
    except StopRequested as stop:
        stop.state = state
        raise


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """(S,) greedy action of each state (lowest index among ties)."""
    return np.argmax(q, axis=1)


def rollout(mdp: CellMDP, policy: np.ndarray, starts: np.ndarray, max_steps: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Run a deterministic policy from many start states at once, for at most ``max_steps``
    steps (0: the layout's step limit).

    Returns (total duration [s] with the time reward or return with the paper's, finished) per
    start.
    """
    max_steps = mdp.layout.steps_allowed(max_steps)
    s = np.asarray(starts, dtype=np.int64).copy()
    total = np.zeros(len(s))
    measure = mdp.duration if mdp.mode is Reward.TIME else mdp.reward
    live = ~mdp.terminal[s]
    for _ in range(max_steps):
        if not live.any():
            break
        idx = np.flatnonzero(live)
        a = policy[s[idx]]
        total[idx] += measure[s[idx], a]
        s[idx] = mdp.next_state[s[idx], a]
        live[idx] = ~mdp.terminal[s[idx]]
    return total, mdp.terminal[s]
