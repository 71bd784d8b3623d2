"""Layout: the one owner of the MDP's encoding of a cell's locations, actions and states.

Locations (the kinematic cell): ``0`` home, ``1..N`` the cells (cell ``c{j}`` is location
``j + 1``), ``N + 1`` the pack station. On the paper's abstract grid (section 6, no stations)
the arm is always over a cell and location ``j`` is cell ``j``.

Actions: ``j < N`` moveTo(c_j), ``N`` assemble, ``N + 1`` clean, at the cell the arm is over;
in the game of several arms (:mod:`lvibra.task.game`) also ``N + 2`` home (back from a cell, out
of the other arms' way) and ``N + 3`` wait (until another arm's activity ends).

States: ``location * M + m``, where ``m`` indexes the table configurations an MDP covers (the
base-4 code of :meth:`TableState.encode` when it covers all ``4^N``).

What an action does (:meth:`Layout.apply`) is stated here once, on top of the content effects
of :mod:`lvibra.cell.table`; the tabulated MDP, the plans, the Gymnasium environment and the
simulated society all ask this module rather than re-deriving an index.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol, TypeVar

import numpy as np

from lvibra.cell.table import AFTER_ASSEMBLE, AFTER_CLEAN, N_CONTENTS, PACKED, Content, TableState
from lvibra.errors import LvibraError, ParameterError

HOME = "home"
PACK = "pack"


class ActionKind(StrEnum):
    """What a motion primitive (or a decision) does. The string is its name in files."""

    MOVE = "move"
    ASSEMBLE = "assemble"
    ASSEMBLE_FAIL = "assemble_fail"
    """An assemble where there is no clean piece: the attempt's motion, nothing packed."""
    CLEAN = "clean"
    CONNECT = "connect"
    """A motion that joins two primitives of an exported tour."""


Index = TypeVar("Index", int, np.ndarray)
"""An index, or an integer array of indices."""

Controller = Callable[[int, TableState], int]
"""A policy: (arm location index, table) -> action index, in this module's encoding."""


class PolicyObject(Protocol):
    """A policy as an object (a learned policy file, a network): ``act`` gives the action."""

    def act(self, location: int, table: TableState) -> int:
        """The action index for the arm at ``location`` over ``table``."""
        ...


AnyPolicy = Controller | PolicyObject
"""What the control agent accepts: a Controller callable or a PolicyObject."""


def cell_name(index: int) -> str:
    """The location name of cell ``index`` (row-major: ``c{row*cols+col}``)."""
    return f"c{index}"


@dataclass(frozen=True)
class Outcome:
    """What one action does: where the arm ends, the table after, and which motion runs."""

    location: int
    table: TableState
    kind: ActionKind
    """The primitive executed: move, assemble, assemble_fail or clean."""
    cell: int
    """The cell moved to or acted on; -1 for an action that cannot act (see ``valid``)."""
    valid: bool
    """False for an action that does nothing: moveTo the cell the arm is over, assemble or
    clean away from a cell (kinematic cell only; on the paper's grid every action is valid)."""


@dataclass(frozen=True)
class Layout:
    """The encoding of one grid: locations, actions and their effects."""

    rows: int
    cols: int
    stations: bool = True
    """True for the kinematic cell (home and pack are locations); False for the paper's
    abstract grid, where the arm is always over a cell."""

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise LvibraError(f"a grid of {self.rows}x{self.cols} cells has no cell; rows and cols must be >= 1")

    # --- sizes ------------------------------------------------------------------------------

    @property
    def n_cells(self) -> int:
        """N, the cells of the grid."""
        return self.rows * self.cols

    @property
    def n_locations(self) -> int:
        """L: home, the cells, pack (N + 2), or the cells only (N) on the paper's grid."""
        return self.n_cells + 2 if self.stations else self.n_cells

    @property
    def n_actions(self) -> int:
        """A: moveTo each cell, assemble, clean (N + 2)."""
        return self.n_cells + 2

    @property
    def n_configs(self) -> int:
        """C^N, the configurations of the table."""
        return N_CONTENTS**self.n_cells

    @property
    def n_states(self) -> int:
        """L x C^N, the states of the full MDP."""
        return self.n_locations * self.n_configs

    def q_table_size(self) -> int:
        """Entries of a tabular Q-function over every state: L x C^N x A."""
        return self.n_states * self.n_actions

    @property
    def step_limit(self) -> int:
        """The default most actions of an episode or a plan: 10 per cell, plus 10."""
        return 10 * self.n_cells + 10

    def steps_allowed(self, max_steps: int = 0) -> int:
        """The most actions of an episode or a plan: ``max_steps``, or the default
        :attr:`step_limit` when it is 0."""
        if max_steps < 0:
            raise ParameterError("max_steps", f"= {max_steps} must be >= 0 (0: {self.step_limit}, the default)")
        return max_steps or self.step_limit

    # --- locations --------------------------------------------------------------------------

    @property
    def home_location(self) -> int:
        """The home position's index (-1 on the paper's grid, which has none)."""
        return 0 if self.stations else -1

    @property
    def start_location(self) -> int:
        """Where every task starts: home (the first cell on the paper's grid)."""
        return 0

    @property
    def pack_location(self) -> int:
        """The pack station's index (-1 on the paper's grid, which has none)."""
        return self.n_cells + 1 if self.stations else -1

    def location_of(self, cell: int) -> int:
        """The location index of cell ``cell``."""
        return cell + 1 if self.stations else cell

    def cell_at(self, location: int) -> int:
        """The cell the arm is over at ``location``; -1 at home or pack."""
        cell = location - 1 if self.stations else location
        return cell if 0 <= cell < self.n_cells else -1

    @property
    def cell_locations(self) -> np.ndarray:
        """(N,) the location of each cell."""
        return np.array([self.location_of(c) for c in range(self.n_cells)])

    @property
    def cell_names(self) -> tuple[str, ...]:
        """``("c0", ..., "c{N-1}")``."""
        return tuple(cell_name(i) for i in range(self.n_cells))

    @property
    def locations(self) -> tuple[str, ...]:
        """The name of every location, in index order."""
        cells = self.cell_names
        return (HOME, *cells, PACK) if self.stations else cells

    # --- actions ----------------------------------------------------------------------------

    @property
    def assemble_action(self) -> int:
        """The index of assemble (N)."""
        return self.n_cells

    @property
    def clean_action(self) -> int:
        """The index of clean (N + 1)."""
        return self.n_cells + 1

    @property
    def home_action(self) -> int:
        """The index of going home from a cell (N + 2; the game of several arms only)."""
        return self.n_cells + 2

    @property
    def wait_action(self) -> int:
        """The index of waiting for another arm (N + 3; the game of several arms only)."""
        return self.n_cells + 3

    @property
    def n_team_actions(self) -> int:
        """Actions of an arm in the game of several arms: the N + 2 above, home and wait."""
        return self.n_cells + 4

    def team_action_name(self, action: int) -> str:
        """:meth:`action_name`, and ``"move home"`` or ``"wait"`` for the game's own two."""
        if action == self.home_action:
            return "move home"
        if action == self.wait_action:
            return "wait"
        return self.action_name(action)

    def move_action(self, cell: int) -> int:
        """The index of moveTo(c_cell)."""
        return cell

    def action_kind(self, action: int) -> ActionKind:
        """MOVE, ASSEMBLE or CLEAN; LvibraError outside [0, A)."""
        if not 0 <= action < self.n_actions:
            raise LvibraError(f"action {action} is outside [0, {self.n_actions}) for a {self.rows}x{self.cols} grid")
        if action < self.n_cells:
            return ActionKind.MOVE
        return ActionKind.ASSEMBLE if action == self.assemble_action else ActionKind.CLEAN

    def action_name(self, action: int) -> str:
        """``"move c3"``, ``"assemble"`` or ``"clean"``."""
        kind = self.action_kind(action)
        return f"move {cell_name(action)}" if kind is ActionKind.MOVE else kind.value

    # --- states -----------------------------------------------------------------------------

    def state(self, location: Index, config: Index, n_configs: int | None = None) -> Index:
        """State index of the arm at ``location`` over configuration index ``config`` (ints,
        or integer arrays of the same shape)."""
        return location * (self.n_configs if n_configs is None else n_configs) + config

    def split(self, state: int, n_configs: int | None = None) -> tuple[int, int]:
        """(location, configuration index) of a state index."""
        location, config = divmod(int(state), self.n_configs if n_configs is None else n_configs)
        return location, config

    # --- what an action does ----------------------------------------------------------------

    def effect(self, location: int, action: int, content: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """What ``action`` does with the arm at ``location``, for an array of contents of the
        cell the arm is over (one per table; ignored off the grid): (location after, content
        of that cell after, valid). The one statement of the effects; :meth:`apply` is it for
        one table, the tabulated MDP for every configuration at once.

        moveTo(c_j) takes the arm over c_j. assemble at a clean piece takes it to the pack
        station (the cell becomes ``*``; on the paper's grid the arm stays); anywhere else on
        the grid it is a failed attempt that changes nothing. clean wipes the trash off the
        cell (T -> *, PT -> P). An invalid action (see :class:`Outcome`) changes nothing.
        """
        kind = self.action_kind(action)
        content = np.asarray(content)
        stay = np.full(content.shape, location)
        if not self.valid_mask(location)[action]:
            return stay, content, False
        if kind is ActionKind.MOVE:
            return np.full(content.shape, self.location_of(action)), content, True
        if kind is ActionKind.CLEAN:
            return stay, AFTER_CLEAN[content], True
        end = self.pack_location if self.stations else location
        return np.where(PACKED[content], end, location), AFTER_ASSEMBLE[content], True

    def apply(self, location: int, table: TableState, action: int) -> Outcome:
        """The effect of ``action`` with the arm at ``location`` over ``table`` (see
        :meth:`effect`)."""
        kind = self.action_kind(action)
        if len(table.cells) != self.n_cells:
            raise LvibraError(f"table {table} has {len(table.cells)} cells but the grid has {self.n_cells}")
        here = self.cell_at(location)
        content = table.cells[here] if here >= 0 else Content.EMPTY
        after_location, after, valid = self.effect(location, action, np.array([int(content)]))
        cell = action if kind is ActionKind.MOVE else here
        if not valid:
            return Outcome(location, table, kind, cell, False)
        if kind is ActionKind.MOVE:
            return Outcome(int(after_location[0]), table, kind, cell, True)
        if kind is ActionKind.ASSEMBLE and not PACKED[content]:
            kind = ActionKind.ASSEMBLE_FAIL
        return Outcome(int(after_location[0]), table.with_cell(here, Content(int(after[0]))), kind, cell, True)

    def valid_masks(self) -> np.ndarray:
        """(L, A) bool: :meth:`valid_mask` of every location."""
        return np.stack([self.valid_mask(location) for location in range(self.n_locations)])

    def valid_mask(self, location: int) -> np.ndarray:
        """(A,) bool: the actions that do something with the arm at ``location``."""
        mask = np.ones(self.n_actions, dtype=bool)
        if not self.stations:
            return mask
        here = self.cell_at(location)
        if here >= 0:
            mask[here] = False
        else:
            mask[self.n_cells:] = False
        return mask


def paper_q_table_size(n_cells: int) -> int:
    """The paper's Q-table size N x C^N x Na (section 6: 2 x 4^2 x 4 = 128 for two cells)."""
    return Layout(1, n_cells, stations=False).q_table_size()
