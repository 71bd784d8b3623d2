"""Where training episodes start: a table with a piece (or the given one), the arm at the
start location (or anywhere)."""

from __future__ import annotations

import math

import numpy as np

from lvibra.cell.table import IS_PIECE, TableState
from lvibra.errors import LvibraError
from lvibra.learning.mdp import CellMDP
from lvibra.learning.tabular.config import QConfig


class StartSampler:
    """Draws episode start states: a random table with a piece (or ``config.start_table``),
    the arm at the MDP's start location (or a random location with ``random_location``).

    With a curriculum, the most pieces a start table may hold grows from 1 to every cell over
    the first ``curriculum`` share of the episodes.
    """

    def __init__(self, mdp: CellMDP, config: QConfig) -> None:
        self.mdp = mdp
        self.config = config
        if config.start_table:
            table = TableState.parse(config.start_table, mdp.rows, mdp.cols)
            pool = np.array([mdp.config_index(table)], dtype=np.int64)
        else:
            pool = np.flatnonzero(~mdp.config_terminal)
        if len(pool) == 0:
            raise LvibraError("no start table with a piece to learn from")
        pieces = IS_PIECE[mdp.digits[pool]].sum(axis=1)
        order = np.argsort(pieces, kind="stable")
        self.pool = pool[order]
        # up_to[k]: how many pool tables hold at most k pieces.
        self.up_to = np.searchsorted(pieces[order], np.arange(mdp.n_cells + 1), side="right")

    def draw(self, rng: np.random.Generator, episodes: np.ndarray) -> np.ndarray:
        """Start states of the episodes with these ids."""
        count = len(episodes)
        size = np.full(count, len(self.pool))
        c, n = self.config, self.mdp.n_cells
        if c.curriculum and len(self.pool) > 1:
            ramp = np.minimum(1.0, episodes / (c.curriculum * c.episodes))
            most = 1 + np.floor(ramp * (n - 1) + 1e-9).astype(np.int64)
            size = np.maximum(self.up_to[np.minimum(most, n)], 1)
        m = self.pool[(rng.random(count) * size).astype(np.int64)]
        if c.random_location:
            loc = rng.integers(self.mdp.n_locations, size=count)
        else:
            loc = np.full(count, self.mdp.start_location)
        return self.mdp.layout.state(loc, m, self.mdp.n_configs)

    def draw_one(self, rng: np.random.Generator, episode: int) -> int:
        """The start state of episode ``episode``: what :meth:`draw` gives for it alone, drawn
        from the generator as it draws (the same state, the generator left in the same state),
        without its arrays (the reference loop's hot path: a third of its time went to them)."""
        c, n, size = self.config, self.mdp.n_cells, len(self.pool)
        if c.curriculum and len(self.pool) > 1:
            ramp = min(1.0, episode / (c.curriculum * c.episodes))
            size = max(int(self.up_to[min(1 + math.floor(ramp * (n - 1) + 1e-9), n)]), 1)
        m = int(self.pool[int(rng.random() * size)])
        loc = int(rng.integers(self.mdp.n_locations)) if c.random_location else self.mdp.start_location
        return int(self.mdp.layout.state(loc, m, self.mdp.n_configs))
