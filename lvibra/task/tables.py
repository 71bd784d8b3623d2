"""What the game's rules (:mod:`lvibra.task.game`) read, built once per team: every outcome of
every action at every location and content, the actions offered there, each activity's ticks
and the conflict rows of every ordered pair of arms, as plain Python tuples (numpy scalars are
slow in the game's hot paths)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import ActionKind, Layout
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.motion.conflicts import Activities, ConflictTable
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive

Outcome = tuple[int, int, int, int]
"""(activity, end location, changed cell or -1, that cell's content after)."""


def pair_index(i: int, j: int, n_arms: int) -> int:
    """The position of the pair ``i < j`` among every pair of ``n_arms`` arms, in the order
    (0, 1), (0, 2), ..., (1, 2), ..."""
    return i * n_arms - i * (i + 1) // 2 + (j - i - 1)


@dataclass(frozen=True)
class GameTables:
    """The game's tables for one team (see the module docstring)."""

    layout: Layout
    activities: Activities
    durations: np.ndarray
    """(N_arms, A) ticks of every activity of each arm; read-only."""
    tick_list: tuple[tuple[int, ...], ...]
    pairs: tuple[np.ndarray, ...]
    """Every pair's conflict table (``i < j``, :func:`pair_index` order); read-only."""
    conflict_rows: tuple[tuple[tuple[tuple[bool, ...], ...], ...], ...]
    """``[k][j][a][b]``: activity ``a`` of arm ``k`` conflicts with ``b`` of arm ``j`` (empty for j == k)."""
    outcomes: tuple[tuple[tuple[Outcome, ...], ...], ...]
    """``[location][content of its cell][action]`` for the Layout's actions and home."""
    offered_rows: tuple[tuple[tuple[bool, ...], ...], ...]
    """``[location][content]``: the actions offered before the other arms are considered."""
    cells: tuple[int, ...]
    """The cell at each location (-1 for home and pack)."""
    rests: tuple[int, ...]
    """The rest activity at each location."""
    moves_from: tuple[tuple[bool, ...], ...]
    """``[location][cell]``: a move from there to the cell exists."""
    home: int
    wait: int

    @classmethod
    def build(cls, models: tuple[MotionModel, ...], pairs: tuple[ConflictTable, ...]) -> GameTables:
        if not models:
            raise LvibraError("a team has at least one arm")
        first = models[0]
        if any((m.rows, m.cols) != (first.rows, first.cols) or m.period != first.period for m in models):
            raise LvibraError("the arms' motion models must share one grid and one sampling period")
        n_arms = len(models)
        if len(pairs) != n_arms * (n_arms - 1) // 2:
            raise LvibraError(f"{n_arms} arms need {n_arms * (n_arms - 1) // 2} conflict tables (one per pair), "
                              f"not {len(pairs)}")
        layout = first.layout
        acts = Activities(layout)
        durations = np.stack([np.array([_ticks(acts.primitive(m, i), m.period) for i in range(acts.n)]) for m in models])
        durations.flags.writeable = False
        tables = []
        for pair in pairs:
            table = np.asarray(pair.table, dtype=bool)
            table.flags.writeable = False
            tables.append(table)
        plain = [tuple(tuple(bool(c) for c in row) for row in t) for t in tables]
        flipped = [tuple(tuple(bool(c) for c in row) for row in t.T) for t in tables]
        rows = tuple(tuple(() if j == k else plain[pair_index(k, j, n_arms)] if k < j
                           else flipped[pair_index(j, k, n_arms)] for j in range(n_arms)) for k in range(n_arms))
        outcomes, offered = _tabulate(layout, acts)
        return cls(
            layout=layout, activities=acts, durations=durations,
            tick_list=tuple(tuple(int(t) for t in row) for row in durations), pairs=tuple(tables),
            conflict_rows=rows, outcomes=outcomes, offered_rows=offered,
            cells=tuple(layout.cell_at(loc) for loc in range(layout.n_locations)),
            rests=tuple(acts.rest(loc) for loc in range(layout.n_locations)),
            moves_from=tuple(tuple(bool(v) for v in layout.valid_mask(loc)[: layout.n_cells])
                             for loc in range(layout.n_locations)),
            home=layout.home_action, wait=layout.wait_action,
        )

    def pair_table(self, i: int, j: int) -> np.ndarray:
        """(A, A) bool: activity ``a`` of arm ``i`` conflicts with ``b`` of arm ``j`` at ``[a, b]``."""
        n_arms = len(self.tick_list)
        if i == j or not (0 <= i < n_arms and 0 <= j < n_arms):
            raise LvibraError(f"no conflict table between arms {i} and {j} of {n_arms}")
        return self.pairs[pair_index(i, j, n_arms)] if i < j else self.pairs[pair_index(j, i, n_arms)].T


def _tabulate(layout: Layout, acts: Activities) -> tuple[tuple[tuple[tuple[Outcome, ...], ...], ...],
                                                          tuple[tuple[tuple[bool, ...], ...], ...]]:
    """Every (location, content of its cell, action) -> outcome, and which are offered."""
    outcomes, offered = [], []
    for location in range(layout.n_locations):
        here = layout.cell_at(location)
        rows, masks = [], []
        for content in range(4):
            cells = [Content.EMPTY] * layout.n_cells
            if here >= 0:
                cells[here] = Content(content)
            table = TableState(layout.rows, layout.cols, tuple(cells))
            row, mask = [], [False] * layout.n_team_actions
            for action in range(layout.n_actions):
                o = layout.apply(location, table, action)
                cell = o.cell if o.valid and o.kind is not ActionKind.MOVE else -1
                row.append((acts.of(location, o), o.location, cell, int(o.table.cells[cell]) if cell >= 0 else 0))
                if o.kind is ActionKind.MOVE:  # on from an empty cell, home or pack only
                    useful = here < 0 or content == Content.EMPTY
                else:
                    useful = o.kind is ActionKind.ASSEMBLE or \
                        (o.kind is ActionKind.CLEAN and content in (Content.TRASH, Content.PIECE_TRASH))
                mask[action] = o.valid and useful
            # Home from a cell: the reverse of home -> cell, the same swept volume and time; it
            # is offered only to an arm that can do nothing else (Team.mask).
            home = layout.home_location
            row.append((acts.move(home, here) if here >= 0 else acts.rest(location), home, -1, 0))
            rows.append(tuple(row))
            masks.append(tuple(mask))
        outcomes.append(tuple(rows))
        offered.append(tuple(masks))
    return tuple(outcomes), tuple(offered)


def _ticks(primitive: Primitive | None, period: float) -> int:
    return 0 if primitive is None else round(primitive.duration / period)
