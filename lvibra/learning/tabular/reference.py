"""The reference Q-learning loop: one episode at a time, one update at a time (section 4).

The readable statement of the algorithm; :mod:`lvibra.learning.tabular.batched` is the same over
many parallel episodes. The paper's ``alpha = 1/(1 + visits(s, a))`` counts the current visit
(or a constant alpha); epsilon-greedy over the valid actions with ``QConfig.epsilon_at``;
bootstrap only on non-terminal next states; argmax ties go to the lowest action index.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lvibra.errors import StopRequested
from lvibra.learning.mdp import CellMDP
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.curve import curve_stride
from lvibra.learning.tabular.starts import StartSampler
from lvibra.learning.tabular.state import TrainState

Progress = Callable[[TrainState], None]
"""Called now and then with the training state (every 100 episodes or 256 batched steps)."""
StopCheck = Callable[[], bool]
"""Asked at clean boundaries whether to stop (then StopRequested is raised)."""


def never_stop() -> bool:
    """The default StopCheck: never."""
    return False


def run_reference(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState,
    progress: Progress | None = None,
    should_stop: StopCheck = never_stop,
    on_update: Callable[[TrainState, int, int], None] | None = None,
) -> TrainState:
    """Plain Q-learning, one episode and one update at a time, until ``config.episodes``.

    ``on_update(state, s, a)`` is called after every update of Q(s, a).
    """
    q, visits, rng = state.q, state.visits, state.rng
    sampler = StartSampler(mdp, config)
    limit = config.step_limit(mdp.layout)
    gamma = config.gamma
    every = curve_stride(config)
    # A step reads single entries of the model: ndarray.item gives each as a Python scalar in
    # a fraction of the time of indexing. The valid actions of each state come first in its row
    # of ``valid_first``, in the order of their indices (a stable sort), ``n_valid`` of them.
    next_state, reward, terminal = mdp.next_state.item, mdp.reward.item, mdp.terminal.item
    valid_first = np.argsort(~mdp.valid, axis=1, kind="stable").astype(np.int16).item
    n_valid = mdp.valid.sum(axis=1).item
    # The rows of Q the run has met, also as lists (max and index of a short list are several
    # times faster than numpy's on a row); every update writes both, so q stays the table.
    rows: dict[int, list[float]] = {}

    def row(s: int) -> list[float]:
        known = rows.get(s)
        if known is None:
            known = rows[s] = q[s].tolist()
        return known

    def update(s: int, a: int) -> None:
        """The Q-learning rule of section 4 for one step from state s with action a."""
        s_next = next_state(s, a)
        r = reward(s, a)
        target = r if terminal(s_next) else r + gamma * max(row(s_next))
        n = visits.item(s, a) + 1
        visits[s, a] = n
        alpha = config.alpha or 1.0 / (1 + n)
        values = row(s)
        values[a] += alpha * (target - values[a])
        q[s, a] = values[a]
        state.updates += 1
        if on_update is not None:
            on_update(state, s, a)

    while state.started < config.episodes:
        if should_stop():
            raise StopRequested
        episode = state.started
        state.started += 1
        epsilon = config.epsilon_at(episode)
        s = start = sampler.draw_one(rng, episode)
        total = 0.0
        for _ in range(limit):
            # Choose: explore with probability epsilon among the valid actions, else greedy.
            if rng.random() < epsilon:
                a = valid_first(s, int(rng.random() * n_valid(s)))
            else:
                values = row(s)
                a = values.index(max(values))  # the first of the best, as argmax
            # Act and learn from the step.
            s_next = next_state(s, a)
            total += reward(s, a)
            update(s, a)
            s = s_next
            if terminal(s):
                break
        if episode % every == 0:
            state.curve.add_one(episode, total, terminal(s), start)
        if progress is not None and state.started % 100 == 0:
            progress(state)
    state.curve.compact()
    return state
