"""The batched Q-learning trainer: the reference algorithm over ``config.envs`` parallel
episodes sharing one Q-table, in numpy.

All episodes of a batch read the table, then write it: two episodes that update the same
(s, a) in one batch see the same deterministic target, so their updates are applied as the
exact sequential result of k updates: ``T - (T - Q) (v + 1) / (v + k + 1)`` with
``alpha = 1/(1 + visits)``, ``T - (T - Q) (1 - alpha)^k`` with a constant alpha.
"""

from __future__ import annotations

import numpy as np

from lvibra.errors import StopRequested
from lvibra.learning.mdp import CellMDP
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.curve import curve_stride
from lvibra.learning.tabular.reference import Progress, StopCheck, never_stop
from lvibra.learning.tabular.starts import StartSampler
from lvibra.learning.tabular.state import EpisodeBatch, TrainState


class _Learner:
    """The choice and the update rule over a batch of steps, with the tables they read."""

    def __init__(self, mdp: CellMDP, config: QConfig, state: TrainState) -> None:
        self.mdp, self.config, self.state = mdp, config, state
        self.q_flat, self.visits_flat = state.q.reshape(-1), state.visits.reshape(-1)
        self.valid_count = mdp.valid.sum(axis=1)
        self.valid_cumsum = np.cumsum(mdp.valid, axis=1, dtype=np.int8)
        # max_a Q(s, a) of every state, kept in step with Q: a target reads one number instead
        # of a row of the table (on a large table the random row reads are what costs).
        self.v = np.max(state.q, axis=1)

    def choose(self, s: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        """Epsilon-greedy actions in states ``s`` of episodes ``episodes``: explore uniformly
        among the valid actions, else the greedy action (lowest index among ties)."""
        rng = self.state.rng
        explore = rng.random(len(s)) < self.config.epsilon_at(episodes)
        a = np.argmax(self.state.q[s], axis=1)
        if explore.any():
            se = s[explore]
            k = (rng.random(len(se)) * self.valid_count[se]).astype(np.int64)
            a[explore] = np.argmax(self.valid_cumsum[se] > k[:, None], axis=1)
        return a

    def update(self, s: np.ndarray, a: np.ndarray) -> None:
        """The rule of section 4 for a batch of steps; the steps that share an (s, a) share
        its target and are applied as that many sequential updates."""
        mdp, config, q, v = self.mdp, self.config, self.state.q, self.v
        s_next = mdp.next_state[s, a]
        target = mdp.reward[s, a] + config.gamma * np.where(mdp.terminal[s_next], 0.0, v[s_next])
        flat = s * mdp.n_actions + a
        self.state.updates += len(s)
        if config.alpha == 1.0:
            # Every update of a pair sets it to its (shared) target: no need to group them.
            # A constant alpha needs no visit counts, so none are kept.
            self.q_flat[flat] = target
            v[s] = np.max(q[s], axis=1)
            return
        unique, first, counts = np.unique(flat, return_index=True, return_counts=True)
        t = target[first]
        v0 = self.visits_flat[unique]
        if config.alpha:
            keep = (1.0 - config.alpha) ** counts
        else:
            keep = (v0 + 1) / (v0 + counts + 1)
        self.q_flat[unique] = t - (t - self.q_flat[unique]) * keep
        self.visits_flat[unique] = v0 + counts
        v[s] = np.max(q[s], axis=1)


def _end_episodes(state: TrainState, config: QConfig, sampler: StartSampler, ended: np.ndarray,
                  done: np.ndarray) -> bool:
    """Record the episodes of slots ``ended`` (``done``: they finished the task) and start new
    ones in their slots while episodes are left. Returns True if every slot is still busy."""
    batch = state.batch
    keep = batch.episode[ended] % curve_stride(config) == 0
    state.curve.add(batch.episode[ended][keep], batch.ret[ended][keep], done[keep], batch.start[ended][keep])
    remaining = config.episodes - state.started
    restart, stop = ended[:remaining], ended[remaining:]
    batch.episode[stop] = -1
    if len(restart):
        ids = np.arange(state.started, state.started + len(restart))
        batch.restart(restart, sampler.draw(state.rng, ids), ids)
        state.started += len(restart)
    return len(stop) == 0


def run_batched(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState,
    progress: Progress | None = None,
    should_stop: StopCheck = never_stop,
) -> TrainState:
    """The same Q-learning over ``config.envs`` parallel episodes sharing one table."""
    sampler = StartSampler(mdp, config)
    learner = _Learner(mdp, config, state)
    limit = config.step_limit(mdp.layout)
    if len(state.batch) == 0:  # fresh: start the first batch of episodes
        n = min(config.envs, config.episodes)
        state.batch = EpisodeBatch.starting(sampler.draw(state.rng, np.arange(n)), np.arange(n))
        state.started = n
    batch = state.batch
    iteration = 0
    # Progress, stop and checkpoint checks every 256 iterations, or every 65 536 episode steps
    # when that comes sooner: a signal is heeded within a fraction of a second however many
    # episodes run in parallel (with 2^20 of them, 256 iterations took a minute).
    every = max(1, min(256, (1 << 16) // max(len(batch), 1)))
    everyone = np.arange(len(batch))
    all_live = bool(np.all(batch.episode >= 0))
    while all_live or np.any(batch.episode >= 0):
        iteration += 1
        if iteration % every == 0:
            if progress is not None:
                progress(state)
            if should_stop():
                raise StopRequested
        live = everyone if all_live else np.flatnonzero(batch.episode >= 0)
        s = batch.state[live]
        a = learner.choose(s, batch.episode[live])
        s_next = mdp.next_state[s, a]
        done = mdp.terminal[s_next]
        r = mdp.reward[s, a]
        learner.update(s, a)
        batch.state[live] = s_next
        batch.steps[live] += 1
        batch.ret[live] += r
        ended = done | (batch.steps[live] >= limit)
        if ended.any():
            all_live = _end_episodes(state, config, sampler, live[ended], done[ended]) and all_live
    state.curve.compact()
    if progress is not None:
        progress(state)
    return state
