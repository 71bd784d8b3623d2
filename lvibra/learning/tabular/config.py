"""The options of a Q-learning run, their recommended values per reward, and the sizes of a run."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.errors import ParameterError
from lvibra.learning.modes import QInit, Reward, choose


@dataclass(frozen=True)
class QConfig:
    """Options of a Q-learning run (each docstring is the CLI help)."""

    episodes: int = 20_000
    """Training episodes."""
    alpha: float = 0.0
    """Learning rate: 0 means the paper's alpha = 1/(1 + visits(s, a)); a value in (0, 1] is a
    constant rate (1 is the deterministic Q-learning rule of Mitchell 1997, ch. 13)."""
    gamma: float = 1.0
    """Discount factor: 1.0 makes the return minus the task time (time reward); the paper's
    Table 1 implies 0.9."""
    q_init: QInit = QInit.ZERO
    """Initial Q-values: "zero", or "bound" (time reward): minus a lower bound of the time
    still needed (CellMDP.remaining_bound). Both are optimistic, so the greedy choice keeps
    trying what it has not yet tried."""
    epsilon: float = 0.2
    """Exploration rate at the first episode (the paper: 20% of actions)."""
    epsilon_decay: float = 0.99
    """Factor applied to the exploration rate every ``epsilon_decay_every`` episodes (the
    paper: 0.99)."""
    epsilon_decay_every: int = 1
    """Episodes between two decays of the exploration rate."""
    max_steps: int = 0
    """Step limit of an episode; 0 means the layout's (10 per cell plus 10)."""
    seed: int = 0
    """Seed of the generator that draws start tables and exploration."""
    envs: int = 1
    """Parallel episodes sharing the Q-table; 1 runs the plain reference loop."""
    curriculum: float = 0.0
    """Fraction of the episodes over which the most pieces a random start table may hold grows
    from 1 to all cells, so values are learned from the nearly finished tasks up (0: every
    start table is drawn from all tables with a piece from the first episode on)."""
    random_location: bool = False
    """Start each episode with the arm at a random location (else at the MDP's start)."""
    start_table: str = ""
    """Start every episode from this table (e.g. "PT,T;P,*"); empty draws a random table with
    at least one piece."""
    checkpoint_every: float = 30.0
    """Seconds between checkpoints (taken at episode-batch boundaries)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_init", choose(QInit, self.q_init, "q_init"))
        checks = (
            ("episodes", 1 <= self.episodes <= MAX_EPISODES, f"must be in [1, {MAX_EPISODES:,}]"),
            ("gamma", 0.0 <= self.gamma <= 1.0, "must be in [0, 1]"),
            ("alpha", 0.0 <= self.alpha <= 1.0, "must be 0 (the paper's 1/(1 + visits)) or in (0, 1]"),
            ("epsilon", 0.0 <= self.epsilon <= 1.0, "must be in [0, 1]"),
            ("epsilon_decay", 0.0 < self.epsilon_decay <= 1.0, "must be in (0, 1]"),
            ("epsilon_decay_every", self.epsilon_decay_every >= 1, "must be >= 1"),
            ("max_steps", self.max_steps >= 0, "must be >= 0"),
            ("curriculum", 0.0 <= self.curriculum <= 1.0, "must be in [0, 1]"),
            ("envs", 1 <= self.envs <= MAX_ENVS, f"must be in [1, {MAX_ENVS}] (parallel episodes)"),
            ("seed", self.seed >= 0, "must be >= 0"),
        )
        for name, ok, bound in checks:
            if not ok:
                raise ParameterError(name, f"= {getattr(self, name)} {bound}")

    def epsilon_at(self, episode: int | np.ndarray) -> float | np.ndarray:
        """The exploration rate of episode ``episode`` (an id, or an array of ids): epsilon
        decayed by epsilon_decay every epsilon_decay_every episodes."""
        return self.epsilon * self.epsilon_decay ** (episode // self.epsilon_decay_every)

    def step_limit(self, layout: Layout) -> int:
        """The most steps of an episode: max_steps, or the layout's step limit."""
        return layout.steps_allowed(self.max_steps)

    def to_json(self) -> str:
        """The options as canonical JSON (what a checkpoint records)."""
        return json.dumps(asdict(self), sort_keys=True)


TIME_DEFAULTS: dict[str, Any] = {"alpha": 1.0, "gamma": 1.0, "q_init": QInit.BOUND, "curriculum": 0.5}
"""Q-learning options for the time reward (see README, "Learning"): the exact update of a
deterministic MDP, no discount (the return is minus the task time), values started at an
optimistic lower bound of the remaining time, and a curriculum over the number of pieces."""
PAPER_DEFAULTS: dict[str, Any] = {
    "alpha": 0.0, "gamma": 0.9, "q_init": QInit.ZERO, "random_location": True, "epsilon": 0.2, "epsilon_decay": 0.99,
    "epsilon_decay_every": 10_000,
}
"""Q-learning options for the paper reward: section 4's alpha = 1/(1 + visits), gamma 0.9 (see
lvibra.learning.paper), exploration 20% decayed by 0.99 every 10 000 episodes."""


MAX_EPISODES = 10**10
"""Most training episodes of one run: about a day of the batched trainer at its fastest (some
1e5 episodes per second on this project's 2-core reference machine); more is a typo."""
MAX_ENVS = 1 << 20
"""Most parallel episodes of the batched trainer (its episode arrays take about 40 bytes each)."""
EPISODES_PER_STATE, MIN_EPISODES = 20, 50_000
"""Default training episodes: this many per state, at least that many in all."""
ENVS, LARGE_ENVS, LARGE_STATES = 256, 4096, 100_000
"""Default parallel episodes: ENVS, or LARGE_ENVS above LARGE_STATES states."""


def default_episodes(n_states: int) -> int:
    """Training episodes for an MDP of ``n_states`` states when none are asked for: 20 per
    state, at least 50 000."""
    return max(MIN_EPISODES, EPISODES_PER_STATE * n_states)


def default_envs(n_states: int) -> int:
    """Parallel episodes for an MDP of ``n_states`` states when none are asked for: 256, or
    4096 above 100 000 states."""
    return LARGE_ENVS if n_states > LARGE_STATES else ENVS


def config_for(reward: Reward | str, states: int | None = None, **overrides: object) -> QConfig:
    """The recommended options of a reward, with ``overrides`` (None values ignored).

    With ``states`` (the MDP's number of states), episodes and envs not given default to
    :func:`default_episodes` and :func:`default_envs` of that size.
    """
    base = dict(TIME_DEFAULTS if choose(Reward, reward, "reward") is Reward.TIME else PAPER_DEFAULTS)
    if states is not None:
        base.update(episodes=default_episodes(states), envs=default_envs(states))
    base.update({k: v for k, v in overrides.items() if v is not None})
    fields = {f.name for f in dataclasses.fields(QConfig)}
    unknown = set(base) - fields
    if unknown:
        raise ParameterError("overrides", f"{sorted(unknown)} are not Q-learning options; known: {sorted(fields)}")
    return QConfig(**base)
