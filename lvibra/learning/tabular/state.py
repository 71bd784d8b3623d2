"""TrainState: everything a Q-learning run needs to continue exactly where it stopped.

Its parts, one concern each: the tables (Q and visits), the generator and counters, the
episodes in flight of the batched trainer (:class:`EpisodeBatch`) and the learning curve
(:class:`LearningCurve`). :mod:`lvibra.learning.tabular.checkpoint` writes and reads all of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvibra.learning.mdp import CellMDP
from lvibra.learning.modes import QInit
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.curve import LearningCurve


def _ints() -> np.ndarray:
    return np.zeros(0, dtype=np.int64)


@dataclass
class EpisodeBatch:
    """The episodes in flight of the batched trainer, one entry per parallel slot."""

    state: np.ndarray = field(default_factory=_ints)
    """State of each slot's episode."""
    steps: np.ndarray = field(default_factory=_ints)
    """Steps it has taken."""
    ret: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Return so far."""
    episode: np.ndarray = field(default_factory=_ints)
    """Episode id; -1 for a slot left idle (no episodes left to start)."""
    start: np.ndarray = field(default_factory=_ints)
    """Start state of the episode."""

    @classmethod
    def starting(cls, states: np.ndarray, ids: np.ndarray) -> EpisodeBatch:
        """Fresh episodes ``ids`` from start states ``states``."""
        n = len(states)
        return cls(states, np.zeros(n, dtype=np.int64), np.zeros(n), ids.astype(np.int64), states.copy())

    def __len__(self) -> int:
        return len(self.state)

    @property
    def running(self) -> int:
        """Slots with an episode in flight."""
        return int(np.sum(self.episode >= 0))

    def restart(self, slots: np.ndarray, states: np.ndarray, ids: np.ndarray) -> None:
        """Start episodes ``ids`` from ``states`` in ``slots``."""
        self.state[slots] = states
        self.start[slots] = states
        self.steps[slots] = 0
        self.ret[slots] = 0.0
        self.episode[slots] = ids

    def arrays(self) -> dict[str, np.ndarray]:
        """The batch as named arrays (for a checkpoint file)."""
        return {"env_state": self.state, "env_steps": self.steps, "env_return": self.ret,
                "env_episode": self.episode, "env_start": self.start}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> EpisodeBatch:
        """Inverse of :meth:`arrays`."""
        return cls(*(a[f"env_{k}"].copy() for k in ("state", "steps", "return", "episode", "start")))


def q_table_problem(q: np.ndarray, valid: np.ndarray) -> str | None:
    """What breaks the invariant of a Q-table (:meth:`TrainState.fresh` sets it, the updates
    keep it): finite values on the ``valid`` actions, -inf on the others. None when it holds."""
    bad = int(np.count_nonzero(valid & ~np.isfinite(q)))
    if bad:
        return f"q holds {bad} NaN or infinite values on valid actions"
    if np.any(~valid & ~np.isneginf(q)):
        return "q is not -inf on every invalid action"
    return None


@dataclass
class TrainState:
    """Everything a run needs to continue exactly where it stopped."""

    q: np.ndarray
    """(S, A) the Q-table (-inf on invalid actions)."""
    visits: np.ndarray
    """Visits of each (s, a): counted by the reference loop, and by the batched trainer for the
    paper's alpha, the only rule that reads them."""
    rng: np.random.Generator
    """The one generator of start tables and exploration."""
    started: int = 0
    """Episodes started so far."""
    updates: int = 0
    """Q-updates so far."""
    batch: EpisodeBatch = field(default_factory=EpisodeBatch)
    """Episodes in flight (batched trainer)."""
    curve: LearningCurve = field(default_factory=LearningCurve)
    """Every k-th finished episode (see :func:`lvibra.learning.tabular.curve.curve_stride`)."""

    @classmethod
    def fresh(cls, mdp: CellMDP, config: QConfig) -> TrainState:
        """Initial Q (``config.q_init``) on valid actions, -inf on invalid ones; no visits."""
        start = np.zeros(mdp.n_states)
        if config.q_init is QInit.BOUND:
            start = -mdp.remaining_bound()
        q = np.where(mdp.valid, start[:, None], -np.inf)
        return cls(q, np.zeros(q.shape, dtype=np.int32), np.random.default_rng(config.seed))

    @property
    def finished(self) -> int:
        """Episodes finished so far."""
        return self.started - self.batch.running
