"""What a learner of several arms is: its kinds, the interface planning and policy files need of it
(:class:`TeamLearner`), its training options, and the grids the tabular learners take.

A learner is a :data:`~lvibra.task.play.Chooser`: ``run(team, table, learner,
"policy")`` plays it greedily. A new kind (the compact learner of a later issue) adds its member
to :class:`LearnerKind` and its trainer and reader to :data:`lvibra.learning.team_learn.LEARNERS`;
the CLI's ``--learner`` takes it from there.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.errors import ParameterError
from lvibra.learning.identity import is_int, is_number
from lvibra.task.game import GameState, Team


class LearnerKind(StrEnum):
    """Who learns in the game of the arms (the CLI's ``--learner``)."""

    INDEPENDENT = "independent"
    """One Q-table per arm over its own observation (table, own location, other's activity)."""
    CENTRAL = "central"
    """One Q-table over the joint state, choosing the acting arm's action."""
    NEURAL = "neural"
    """The compact learner: one network over the cells, parameters shared across cells (on a
    cell of several arms lvibra.learning.neural.team_neural, one network deciding for the arm on
    turn; on one-arm cells lvibra.learning.neural.neural_train)."""


class TeamLearner(Protocol):
    """What planning and the policy file need of a learner of several arms."""

    @property
    def kind(self) -> LearnerKind:
        """Which learner it is (recorded in the policy file)."""

    @property
    def n_values(self) -> int:
        """How many values it learned (Q-table entries, or parameters)."""

    def act(self, team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        """The greedy action of arm ``k`` in ``state``, one that ``mask`` allows."""

    def __call__(self, team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        """:meth:`act`: a learner is a Chooser."""

    def arrays(self) -> dict[str, np.ndarray]:
        """What the policy file stores of it, as named arrays."""


MAX_CELLS = 4
"""The largest grid the tabular learners take [cells]: a 2x2 has some 9,300 decision states;
a 3x3 has too many to visit (the compact learner is for those)."""
DEFAULT_EPISODES = 50_000
"""Training episodes when none are asked for: on panda2 2x2 the central learner's greedy play
then matches the exact makespan on all 240 tables with a piece (seeds 0 to 3)."""
PROGRESS_EVERY = 1_000
"""Episodes between two progress reports."""


@dataclass(frozen=True)
class TeamConfig:
    """Options of a training run of several arms."""

    episodes: int = DEFAULT_EPISODES
    """Training episodes."""
    alpha: float = 1.0
    """Learning rate in (0, 1] (1: the exact update of a deterministic game)."""
    epsilon: float = 0.2
    """Exploration rate at the first episode; it falls linearly to 0 at the last."""
    seed: int = 0
    """Seed of the generator that draws start tables and exploration."""
    tables: tuple[str, ...] = field(default=())
    """Start tables to draw from (e.g. ``("P,T;PT,*",)``); empty: every table with a piece."""

    def __post_init__(self) -> None:
        checks = (
            ("episodes", is_int(self.episodes) and 1 <= self.episodes <= 10**9, "must be an integer in [1, 10^9]"),
            ("alpha", is_number(self.alpha) and 0 < self.alpha <= 1, "must be a number in (0, 1]"),
            ("epsilon", is_number(self.epsilon) and 0 <= self.epsilon <= 1, "must be a number in [0, 1]"),
            ("seed", is_int(self.seed) and self.seed >= 0, "must be an integer >= 0"),
            ("tables", isinstance(self.tables, tuple) and all(isinstance(t, str) for t in self.tables),
             "must be a tuple of table strings"),
        )
        for name, ok, bound in checks:
            if not ok:
                raise ParameterError(name, f"= {getattr(self, name)!r} {bound}")


def piece_tables(rows: int, cols: int) -> tuple[TableState, ...]:
    """Every table of the grid with at least one piece (P or PT), in base-4 order."""
    digits = itertools.product(range(len(Content)), repeat=rows * cols)
    return tuple(TableState(rows, cols, tuple(Content(d) for d in reversed(ds)))
                 for ds in digits if any(IS_PIECE[d] for d in ds))


def check_grid(rows: int, cols: int) -> None:
    """ParameterError unless the tabular learners take a ``rows`` x ``cols`` grid."""
    if rows * cols > MAX_CELLS:
        raise ParameterError("rows", f"x cols = {rows}x{cols} is {rows * cols} cells; the tabular learners of several arms "
                             f"take at most {MAX_CELLS} (a 2x2 grid)")
