"""TrainingProgress: a snapshot of a training run, for a progress bar and a summary line."""

from __future__ import annotations

from dataclasses import dataclass

from lvibra.learning.modes import Reward
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.state import TrainState

RECENT_EPISODES = 1000
"""The recent means are over the last this many recorded episodes."""


@dataclass(frozen=True)
class TrainingProgress:
    """Where a run is, and how its recent episodes went."""

    reward: Reward
    episodes: int
    """Episodes the run is asked for."""
    started: int
    """Episodes started so far."""
    finished: int
    """Episodes finished so far."""
    updates: int
    """Q-updates so far."""
    epsilon: float
    """Exploration rate of the latest episode started."""
    recent: int
    """Recorded episodes the recent figures are over (at most RECENT_EPISODES)."""
    recent_mean: float | None
    """Mean task time [s] (time reward) or mean return (paper reward) of the recent recorded
    episodes; None before any finished."""
    recent_done: float | None
    """Share of the recent recorded episodes that finished the task; None before any."""

    @classmethod
    def of(cls, state: TrainState, config: QConfig, reward: Reward | str) -> TrainingProgress:
        """The snapshot of ``state`` in a run with ``config`` and ``reward``."""
        reward = Reward(reward)
        points = state.curve.points()
        ret, done = points.ret[-RECENT_EPISODES:], points.done[-RECENT_EPISODES:]
        mean = done_share = None
        if len(ret):
            mean = float(-ret.mean() if reward is Reward.TIME else ret.mean())
            done_share = float(done.mean())
        return cls(reward, config.episodes, state.started, state.finished, state.updates,
                   float(config.epsilon_at(state.started)), len(ret), mean, done_share)

    @property
    def measure(self) -> str:
        """What :attr:`recent_mean` measures: "task time" or "return"."""
        return "task time" if self.reward is Reward.TIME else "return"

    def mean_text(self) -> str:
        """:attr:`recent_mean` as text: ``"7.751 s"``, ``"0.500"``, or ``"-"`` before any."""
        if self.recent_mean is None:
            return "-"
        return f"{self.recent_mean:.3f}" + (" s" if self.reward is Reward.TIME else "")
