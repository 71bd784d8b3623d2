"""The cell MDP: state = (arm location, configuration of every cell), deterministic transitions.

:class:`CellMDP` holds the tables; one builder per reward fills them:

* :func:`time_mdp` (the default): the kinematic cell. Locations are home, the N cells and the
  pack station; each step's reward is minus the duration [s] of the executed action, taken from
  the motion model. moveTo the cell the arm is over, and assemble or clean away from a cell, do
  nothing: they are masked as invalid (and cost :attr:`ActionTimes.invalid_cost_s` where a
  caller takes them anyway, as a Gymnasium agent may).
* :func:`paper_mdp`: the abstract grid of the paper's section 6. The arm is always over a cell;
  the actions are moveTo(each cell), assemble, clean, all valid; the reward is the paper's +-1
  shaping (:mod:`lvibra.learning.shaping`). For two cells this is the 2 x 4^2 x 4 = 128-entry
  table.

The encoding (locations, actions, state indices) is the :class:`Layout`'s: states are
``location * M + m`` where ``m`` indexes :attr:`CellMDP.configs`, the sorted base-4 codes of
the table configurations the MDP covers (all 4^N, or those reachable from a start table).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import NamedTuple

import numpy as np

from lvibra.cell.layout import Layout, Outcome
from lvibra.cell.table import (
    AFTER_ASSEMBLE,
    AFTER_CLEAN,
    IS_PIECE,
    PACKED,
    Content,
    TableState,
    digit_value,
)
from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.modes import Reward, ShapingName
from lvibra.learning.shaping import PaperShaping, shaped_rewards, shaping_named
from lvibra.learning.tables import Transitions, all_configs, tabulate
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive


@dataclass(frozen=True, eq=False)
class ActionTimes:
    """The durations [s] of a cell's actions, from its motion model."""

    move_s: np.ndarray
    """(L, N) seconds of moveTo(c_j) from each location."""
    assemble_s: np.ndarray
    """(N,) seconds of a successful assemble at each cell (ends at pack)."""
    assemble_fail_s: np.ndarray
    """(N,) seconds of a failed assemble attempt at each cell."""
    clean_s: np.ndarray
    """(N,) seconds of a clean at each cell."""

    @classmethod
    def of(cls, model: MotionModel) -> ActionTimes:
        """The durations of ``model``'s primitives."""
        return cls(model.move_s, model.assemble_s, model.assemble_fail_s, model.clean_s)

    @property
    def invalid_cost_s(self) -> float:
        """What an action that does nothing costs where a caller takes one [s]: the cell's
        longest action, so that it is never worth taking."""
        return float(max(np.max(self.move_s), np.max(self.assemble_s), np.max(self.clean_s)))


@dataclass(frozen=True, eq=False)
class CellMDP:
    """A deterministic MDP as tables over every state and action (built by :func:`time_mdp`
    or :func:`paper_mdp`)."""

    layout: Layout
    """The encoding of locations, actions and states."""
    mode: Reward
    """The reward the tables hold."""
    configs: np.ndarray = field(repr=False)
    """(M,) sorted base-4 codes of the configurations covered."""
    digits: np.ndarray = field(repr=False)
    """(M, N) int8 content digit of every cell in each configuration."""
    next_state: np.ndarray = field(repr=False)
    """(S, A) index of the next state."""
    reward: np.ndarray = field(repr=False)
    """(S, A) reward of each step."""
    duration: np.ndarray = field(repr=False)
    """(S, A) seconds the step takes (time reward; zeros for the paper's)."""
    valid: np.ndarray = field(repr=False)
    """(S, A) actions that can do something in each state."""
    terminal: np.ndarray = field(repr=False)
    """(S,) states with no piece left."""
    times: ActionTimes | None = None
    """The durations the time reward was built from (None for the paper's)."""
    shaping: PaperShaping | None = None
    """The shaping of the paper reward (None for the time reward)."""

    # --- sizes (the layout's, over the configurations covered) -----------------------------

    @property
    def n_cells(self) -> int:
        """N, the cells of the grid."""
        return self.layout.n_cells

    @property
    def rows(self) -> int:
        """Rows of the grid."""
        return self.layout.rows

    @property
    def cols(self) -> int:
        """Columns of the grid."""
        return self.layout.cols

    @property
    def n_locations(self) -> int:
        """L, the arm's locations."""
        return self.layout.n_locations

    @property
    def n_actions(self) -> int:
        """A, the actions."""
        return self.layout.n_actions

    @property
    def n_configs(self) -> int:
        """M, the configurations covered."""
        return len(self.configs)

    @property
    def n_states(self) -> int:
        """S = L x M."""
        return self.n_locations * self.n_configs

    @property
    def full(self) -> bool:
        """True when the MDP covers every configuration (a configuration's index is its code)."""
        return self.n_configs == self.layout.n_configs

    @property
    def start_location(self) -> int:
        """Where every task starts (the layout's start location)."""
        return self.layout.start_location

    @property
    def invalid_cost_s(self) -> float:
        """What an invalid action costs where a caller takes one [s] (0 for the paper reward)."""
        return self.times.invalid_cost_s if self.times is not None else 0.0

    def remaining_bound(self) -> np.ndarray:
        """(S,) a lower bound of the time [s] still needed from each state (time reward).

        Every piece left must be assembled at its own cell, and a PT cleaned there first; and
        every piece cell the arm is not over must be entered by a move, which costs at least
        the fastest move into that cell from anywhere. The sum never exceeds the true
        remaining time, so ``-bound`` is an optimistic, informative initial Q.
        """
        if self.times is None:
            raise LvibraError("a remaining-time bound exists for the time reward only")
        d, t = self.digits, self.times
        pieces = IS_PIECE[d]
        work = pieces @ t.assemble_s + (d == Content.PIECE_TRASH) @ t.clean_s  # (M,)
        move = t.move_s.copy()
        move[self.layout.cell_locations, np.arange(self.n_cells)] = np.inf  # a move into a cell comes from elsewhere
        enter = move.min(axis=0)  # (N,) fastest move into each cell
        bound = np.empty((self.n_locations, self.n_configs))
        for location in range(self.n_locations):
            need = pieces.copy()
            cell = self.layout.cell_at(location)
            if cell >= 0:
                need[:, cell] = False
            bound[location] = work + need @ enter
        return bound.reshape(-1)

    # --- indexing -------------------------------------------------------------------------

    def config_index(self, table: TableState) -> int:
        """Index of a table's configuration in :attr:`configs`."""
        if table.rows * table.cols != self.n_cells:
            raise LvibraError(
                f"table {table} has {table.rows * table.cols} cells but the MDP has {self.n_cells}"
            )
        code = table.encode()
        if self.full:
            return code
        m = int(np.searchsorted(self.configs, code))
        if m >= len(self.configs) or self.configs[m] != code:
            raise LvibraError(f"table {table} is not among this MDP's configurations")
        return m

    def state(self, location: int, table: TableState) -> int:
        """State index of the arm at ``location`` over ``table``."""
        return self.layout.state(location, self.config_index(table), self.n_configs)

    def decode(self, state: int) -> tuple[int, TableState]:
        """(location, table) of a state index."""
        location, m = self.layout.split(state, self.n_configs)
        return location, TableState.decode(int(self.configs[m]), self.rows, self.cols)

    def action_name(self, action: int) -> str:
        """``"move c3"``, ``"assemble"`` or ``"clean"``."""
        return self.layout.action_name(action)

    def start_states(self, codes: np.ndarray, location: int | None = None) -> np.ndarray:
        """State indices of configurations ``codes`` (base-4) with the arm at ``location``
        (default: the start location)."""
        loc = self.start_location if location is None else location
        m = codes if self.full else np.searchsorted(self.configs, codes)
        return self.layout.state(np.full_like(m, loc), m, self.n_configs)

    @property
    def non_terminal_configs(self) -> np.ndarray:
        """Codes of the configurations that still hold a piece."""
        return self.configs[~self.config_terminal]

    @property
    def config_terminal(self) -> np.ndarray:
        """(M,) True for the configurations that hold no piece (whatever the arm's location)."""
        return ~IS_PIECE[self.digits].any(axis=1)


def _cell_mdp(layout: Layout, mode: Reward, t: Transitions, reward: np.ndarray, duration: np.ndarray,
              times: ActionTimes | None = None, shaping: PaperShaping | None = None) -> CellMDP:
    """The MDP of transitions ``t`` with (L, M, A) rewards and durations."""
    L, M, A = t.next_location.shape
    if layout.n_configs == M:
        next_m = t.next_code
    else:
        next_m = np.searchsorted(t.configs, t.next_code)
        if np.any(t.configs[np.minimum(next_m, M - 1)] != t.next_code):
            raise LvibraError("the configurations given are not closed under the actions")
    S = L * M
    index = np.int32 if S < 2**31 else np.int64
    valid = np.broadcast_to(t.valid[:, None, :], (L, M, A)).reshape(S, A)
    terminal = np.tile(~IS_PIECE[t.digits].any(axis=1), L)
    next_state = layout.state(t.next_location, next_m, M).reshape(S, A).astype(index)
    return CellMDP(layout, mode, t.configs, t.digits, next_state,
                   reward.reshape(S, A), duration.reshape(S, A), valid, terminal, times, shaping)


def time_mdp(model: MotionModel, configs: np.ndarray | None = None) -> CellMDP:
    """The time-reward MDP of a motion model (all configurations, or the sorted ``configs``)."""
    layout, times = model.layout, ActionTimes.of(model)
    t = tabulate(layout, all_configs(layout) if configs is None else configs)
    L, M, A = t.next_location.shape
    duration = np.empty((L, M, A))
    for location in range(L):
        duration[location, :, : layout.n_cells] = times.move_s[location][None, :]
        cell = layout.cell_at(location)
        if cell >= 0:
            packs = PACKED[t.here[location]]
            duration[location, :, layout.assemble_action] = np.where(
                packs, times.assemble_s[cell], times.assemble_fail_s[cell])
            duration[location, :, layout.clean_action] = times.clean_s[cell]
    # An invalid action does nothing and costs the longest action of the cell.
    duration = np.where(t.valid[:, None, :], duration, times.invalid_cost_s)
    return _cell_mdp(layout, Reward.TIME, t, -duration, duration, times=times)


def paper_mdp(
    n_cells: int = 2, shaping: ShapingName | str = ShapingName.TABLE1, rows: int = 1, cols: int | None = None
) -> CellMDP:
    """The paper's abstract grid of ``n_cells`` cells (one row unless ``rows``/``cols`` say
    otherwise), with a named shaping."""
    paper_shaping = shaping_named(shaping)
    cols = n_cells // rows if cols is None else cols
    if rows * cols != n_cells:
        raise ParameterError("n_cells", f"= {n_cells} is not the {rows * cols} cells of a {rows}x{cols} grid")
    layout = Layout(rows, cols, stations=False)
    t = tabulate(layout, all_configs(layout))
    reward = shaped_rewards(layout, t.digits, paper_shaping)
    return _cell_mdp(layout, Reward.PAPER, t, reward, np.zeros(reward.shape), shaping=paper_shaping)


@cache
def _reachable_contents(content: Content) -> frozenset[Content]:
    """Every content a cell holding ``content`` can come to hold (itself included)."""
    reached = {content}
    for after in (AFTER_ASSEMBLE[content], AFTER_CLEAN[content]):
        if after != content:
            reached |= _reachable_contents(Content(int(after)))
    return frozenset(reached)


def reachable_configs(table: TableState) -> np.ndarray:
    """Sorted codes of every configuration the actions can reach from ``table``.

    Each cell can only lose content: P -> *, PT -> P -> *, T -> *.
    """
    codes = np.zeros(1, dtype=np.int64)
    for i, content in enumerate(table.cells):
        values = digit_value(i, np.array(sorted(_reachable_contents(content)), dtype=np.int64))
        codes = (codes[:, None] + values[None, :]).ravel()
    return np.sort(codes)


class StepResult(NamedTuple):
    """One action on the kinematic cell (:func:`step`)."""

    location: int
    """Where the arm ends."""
    table: TableState
    """The table after."""
    seconds: float
    """Duration of the primitive that executes it [s] (0 for an invalid action)."""
    valid: bool
    """False for an action that does nothing (its cost is for the caller to decide)."""
    outcome: Outcome
    """What :meth:`Layout.apply` says the action does."""
    primitive: Primitive | None
    """The motion that executes it (None for an invalid action)."""


def step(model: MotionModel, location: int, table: TableState, action: int) -> StepResult:
    """One action on the kinematic cell, without tables.

    The effect is :meth:`Layout.apply`'s (the one :class:`CellMDP` tabulates); the seconds are
    those of the primitive that executes it.
    """
    outcome = model.layout.apply(location, table, action)
    if not outcome.valid:
        return StepResult(location, table, 0.0, False, outcome, None)
    primitive = model.primitive(location, outcome)
    return StepResult(outcome.location, outcome.table, primitive.duration, True, outcome, primitive)
