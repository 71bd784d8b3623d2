"""The cell MDP: state = (arm location, configuration of every cell), deterministic transitions.

Two reward modes:

* ``time`` (default): the kinematic cell. Locations are home, the N cells and the pack
  station; each step's reward is minus the duration [s] of the executed action, taken from the
  motion model. moveTo the cell the arm is over, and assemble or clean away from a cell, do
  nothing: they are masked as invalid (and cost ``invalid_cost_s`` where a caller takes them
  anyway, as a Gymnasium agent may).
* ``paper``: the abstract grid of the paper's section 6. The arm is always over a cell; the
  actions are moveTo(each cell), assemble, clean, all valid; the reward is the paper's +-1
  shaping (see :data:`SHAPINGS`). For two cells this is the 2 x 4^2 x 4 = 128-entry table.

States are indexed ``location * M + m`` where ``m`` indexes :attr:`CellMDP.configs`, the sorted
base-4 codes of the table configurations the MDP covers (all 4^N, or those reachable from a
start table). Cell i is digit i of the code: ``*`` 0, ``P`` 1, ``T`` 2, ``PT`` 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError

EMPTY, PIECE, TRASH, PIECE_TRASH = (int(c) for c in Content)
RewardMode = Literal["time", "paper"]

MAX_TABLE_STATES = 60_000_000
"""Largest number of (location, configuration) states an MDP table may hold (memory: about
26 bytes per state and action)."""


@dataclass(frozen=True)
class PaperShaping:
    """The +-1 rewards of the paper's section 6, one value per case."""

    name: str
    move_from_piece: float
    """Moving while the arm is over a P or PT cell (the move goes elsewhere)."""
    move_onto_piece: float
    """A move that brings the arm over a P or PT cell (from another cell)."""
    move_stay_on_piece: float
    """moveTo the cell the arm is already over, when it holds P or PT."""
    clean_piece_trash: float
    """clean at PT."""
    clean_piece_or_empty: float
    """clean at P or *."""
    clean_trash: float
    """clean at T."""
    assemble_piece: float
    """assemble at P."""
    assemble_piece_trash: float
    """assemble at PT."""
    assemble_trash_or_empty: float
    """assemble at T or *."""


SHAPINGS = {
    # The section's prose, case by case: penalised for moving while over P or PT, for cleaning
    # P or *, for assembling T, PT or *; rewarded for a move onto P or PT, for cleaning PT, for
    # assembling P. A move from one piece onto another gets both (sum 0).
    "text": PaperShaping("text", -1, +1, -1, +1, -1, 0, +1, -1, -1),
    # What Table 1's twelve numbers were produced with: with gamma = 0.9 these rewards give all
    # twelve within 0.05, while the prose's give four of them about 1.0 off (for instance
    # Q([P,T], clean) = 0.89 in the table, but -1 + 0.9 * 1 = -0.1 under the prose). Only the
    # actions on a piece are scored: assemble P +1, clean PT +1, assemble PT -1, and a null
    # move over a piece -1.
    "table1": PaperShaping("table1", 0, 0, -1, +1, 0, 0, +1, -1, 0),
}


class CellMDP:
    """A deterministic MDP as tables over every state and action.

    Attributes:
        next_state: (S, A) index of the next state.
        reward: (S, A) reward of each step.
        duration: (S, A) seconds the step takes (time mode; zeros in paper mode).
        valid: (S, A) actions that can do something in each state.
        terminal: (S,) states with no piece left.
    """

    def __init__(
        self,
        n_cells: int,
        mode: RewardMode,
        configs: np.ndarray | None = None,
        move_s: np.ndarray | None = None,
        assemble_s: np.ndarray | None = None,
        assemble_fail_s: np.ndarray | None = None,
        clean_s: np.ndarray | None = None,
        shaping: PaperShaping = SHAPINGS["table1"],
        rows: int | None = None,
        cols: int | None = None,
    ) -> None:
        self.n_cells = n = n_cells
        self.mode = mode
        self.rows = rows if rows is not None else 1
        self.cols = cols if cols is not None else n
        self.shaping = shaping
        self.configs = np.arange(4**n, dtype=np.int64) if configs is None else np.asarray(configs, dtype=np.int64)
        self.full = configs is None
        M = len(self.configs)
        if mode == "time":
            if move_s is None or assemble_s is None or assemble_fail_s is None or clean_s is None:
                raise LvibraError("the time reward needs the motion model's durations")
            self.n_locations = n + 2
            self.location_cell = np.array([-1, *range(n), -1])
            self.cell_location = np.arange(1, n + 1)
            self.start_location = 0
            self.pack_location = n + 1
        elif mode == "paper":
            self.n_locations = n
            self.location_cell = np.arange(n)
            self.cell_location = np.arange(n)
            self.start_location = 0
            self.pack_location = -1
        else:
            raise LvibraError(f"reward mode {mode!r} is unknown; use 'time' or 'paper'")
        self.n_actions = n + 2
        self.assemble_action = n
        self.clean_action = n + 1
        L, A = self.n_locations, self.n_actions
        if L * M > MAX_TABLE_STATES:
            raise LvibraError(
                f"{L} locations x {M:,} configurations = {L * M:,} states is more than the "
                f"{MAX_TABLE_STATES:,} a table may hold; use a smaller grid or a start table "
                "with fewer occupied cells"
            )

        powers = 4 ** np.arange(n, dtype=np.int64)
        digits = (self.configs[:, None] // powers[None, :]) % 4  # (M, n)
        self.digits = digits.astype(np.int8)
        pieces = (digits == PIECE) | (digits == PIECE_TRASH)
        config_terminal = ~pieces.any(axis=1)

        next_loc = np.empty((L, M, A), dtype=np.int64)
        next_code = np.empty((L, M, A), dtype=np.int64)
        duration = np.zeros((L, M, A))
        reward = np.zeros((L, M, A))
        valid = np.ones((L, M, A), dtype=bool)
        code = np.broadcast_to(self.configs[None, :], (L, M))
        loc = np.broadcast_to(np.arange(L)[:, None], (L, M))
        here_cell = self.location_cell[:, None].repeat(M, axis=1)  # (L, M), -1 off the grid
        at_cell = here_cell >= 0
        here = np.where(at_cell, np.take_along_axis(digits.T, np.maximum(here_cell, 0), axis=0), EMPTY)
        here_piece = at_cell & ((here == PIECE) | (here == PIECE_TRASH))

        for j in range(n):  # moveTo(c_j)
            next_loc[:, :, j] = self.cell_location[j]
            next_code[:, :, j] = code
            stay = here_cell == j
            if mode == "time":
                duration[:, :, j] = move_s[:, j][:, None]  # type: ignore[index]
                valid[:, :, j] = ~stay
            else:
                onto = (digits[:, j] == PIECE) | (digits[:, j] == PIECE_TRASH)
                reward[:, :, j] = np.where(
                    stay,
                    np.where(here_piece, shaping.move_stay_on_piece, 0.0),
                    np.where(here_piece, shaping.move_from_piece, 0.0)
                    + np.where(onto[None, :], shaping.move_onto_piece, 0.0),
                )

        cell_power = np.where(at_cell, powers[np.maximum(here_cell, 0)], 0)
        cell_index = np.maximum(here_cell, 0)
        # assemble
        a = self.assemble_action
        packs = at_cell & (here == PIECE)
        next_code[:, :, a] = np.where(packs, code - cell_power, code)
        if mode == "time":
            next_loc[:, :, a] = np.where(packs, self.pack_location, loc)
            duration[:, :, a] = np.where(
                packs, assemble_s[cell_index], assemble_fail_s[cell_index]  # type: ignore[index]
            )
            valid[:, :, a] = at_cell
        else:
            next_loc[:, :, a] = loc
            reward[:, :, a] = np.select(
                [here == PIECE, here == PIECE_TRASH],
                [shaping.assemble_piece, shaping.assemble_piece_trash],
                shaping.assemble_trash_or_empty,
            )
        # clean
        c = self.clean_action
        dirty = at_cell & ((here == TRASH) | (here == PIECE_TRASH))
        next_code[:, :, c] = np.where(dirty, code - 2 * cell_power, code)
        next_loc[:, :, c] = loc
        if mode == "time":
            duration[:, :, c] = clean_s[cell_index]  # type: ignore[index]
            valid[:, :, c] = at_cell
        else:
            reward[:, :, c] = np.select(
                [here == PIECE_TRASH, here == TRASH],
                [shaping.clean_piece_trash, shaping.clean_trash],
                shaping.clean_piece_or_empty,
            )

        if mode == "time":
            self.invalid_cost_s = invalid_cost(move_s, assemble_s, clean_s)  # type: ignore[arg-type]
            # An invalid action does nothing and costs the longest action of the cell.
            next_loc = np.where(valid, next_loc, loc[:, :, None])
            next_code = np.where(valid, next_code, code[:, :, None])
            duration = np.where(valid, duration, self.invalid_cost_s)
            reward = -duration
        else:
            self.invalid_cost_s = 0.0

        if self.full:
            next_m = next_code
        else:
            next_m = np.searchsorted(self.configs, next_code)
            if np.any(self.configs[np.minimum(next_m, M - 1)] != next_code):
                raise LvibraError("the configurations given are not closed under the actions")
        S = L * M
        self.n_states = S
        index = np.int32 if S < 2**31 else np.int64
        self.next_state = (next_loc * M + next_m).reshape(S, A).astype(index)
        self.reward = reward.reshape(S, A)
        self.duration = duration.reshape(S, A)
        self.valid = valid.reshape(S, A)
        self.terminal = np.tile(config_terminal, L)
        self.n_configs = M
        self._assemble_s = None if assemble_s is None else np.asarray(assemble_s, dtype=float)
        self._move_s = None if move_s is None else np.asarray(move_s, dtype=float)
        self._clean_s = None if clean_s is None else np.asarray(clean_s, dtype=float)

    def remaining_bound(self) -> np.ndarray:
        """(S,) a lower bound of the time [s] still needed from each state (time mode).

        Every piece left must be assembled at its own cell, and a PT cleaned there first; and
        every piece cell the arm is not over must be entered by a move, which costs at least
        the fastest move into that cell from anywhere. The sum never exceeds the true
        remaining time, so ``-bound`` is an optimistic, informative initial Q.
        """
        if self.mode != "time" or self._assemble_s is None or self._clean_s is None or self._move_s is None:
            raise LvibraError("a remaining-time bound exists for the time reward only")
        d = self.digits
        pieces = (d == PIECE) | (d == PIECE_TRASH)
        work = pieces @ self._assemble_s + (d == PIECE_TRASH) @ self._clean_s  # (M,)
        move = self._move_s.copy()
        move[self.cell_location, np.arange(self.n_cells)] = np.inf  # a move into a cell comes from elsewhere
        enter = move.min(axis=0)  # (N,) fastest move into each cell
        bound = np.empty((self.n_locations, self.n_configs))
        for loc in range(self.n_locations):
            need = pieces.copy()
            cell = self.location_cell[loc]
            if cell >= 0:
                need[:, cell] = False
            bound[loc] = work + need @ enter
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
        return location * self.n_configs + self.config_index(table)

    def decode(self, state: int) -> tuple[int, TableState]:
        """(location, table) of a state index."""
        location, m = divmod(int(state), self.n_configs)
        return location, TableState.decode(int(self.configs[m]), self.rows, self.cols)

    def action_name(self, action: int) -> str:
        """``"move c3"``, ``"assemble"`` or ``"clean"``."""
        if action < self.n_cells:
            return f"move c{action}"
        return "assemble" if action == self.assemble_action else "clean"

    def start_states(self, codes: np.ndarray, location: int | None = None) -> np.ndarray:
        """State indices of configurations ``codes`` (base-4) with the arm at ``location``."""
        loc = self.start_location if location is None else location
        m = codes if self.full else np.searchsorted(self.configs, codes)
        return loc * self.n_configs + m

    @property
    def non_terminal_configs(self) -> np.ndarray:
        """Codes of the configurations that still hold a piece."""
        return self.configs[~self.terminal[: self.n_configs]]


def invalid_cost(move_s: np.ndarray, assemble_s: np.ndarray, clean_s: np.ndarray) -> float:
    """What an action that does nothing costs, where a caller takes one: the cell's longest
    action [s], so that it is never worth taking."""
    return float(max(np.max(move_s), np.max(assemble_s), np.max(clean_s)))


def time_mdp(model, configs: np.ndarray | None = None) -> CellMDP:
    """The time-reward MDP of a motion model (all configurations, or ``configs``)."""
    return CellMDP(
        model.n_cells, "time", configs, model.move_s, model.assemble_s, model.assemble_fail_s,
        model.clean_s, rows=model.rows, cols=model.cols,
    )


def paper_mdp(n_cells: int = 2, shaping: str = "table1", rows: int = 1, cols: int | None = None) -> CellMDP:
    """The paper's abstract grid of ``n_cells`` cells (one row unless ``rows``/``cols`` say
    otherwise), with a named shaping."""
    if shaping not in SHAPINGS:
        raise LvibraError(f"shaping {shaping!r} is unknown; use one of {', '.join(SHAPINGS)}")
    cols = n_cells // rows if cols is None else cols
    if rows * cols != n_cells:
        raise LvibraError(f"a {rows}x{cols} grid does not have {n_cells} cells")
    return CellMDP(n_cells, "paper", shaping=SHAPINGS[shaping], rows=rows, cols=cols)


def reachable_configs(table: TableState) -> np.ndarray:
    """Sorted codes of every configuration the actions can reach from ``table``.

    Each cell can only lose content: P -> *, PT -> P -> *, T -> *.
    """
    options = {EMPTY: [EMPTY], PIECE: [PIECE, EMPTY], TRASH: [TRASH, EMPTY],
               PIECE_TRASH: [PIECE_TRASH, PIECE, EMPTY]}
    codes = np.zeros(1, dtype=np.int64)
    for i, content in enumerate(table.cells):
        values = np.array(options[int(content)], dtype=np.int64) * 4**i
        codes = (codes[:, None] + values[None, :]).ravel()
    return np.sort(codes)


def step(model, location: int, table: TableState, action: int) -> tuple[int, TableState, float, bool]:
    """One action on the kinematic cell, without tables: (location, table, seconds, valid).

    The effect is :meth:`Layout.apply`'s (the one :class:`CellMDP` tabulates); the seconds are
    those of the primitive that executes it (0 for an invalid action: its cost is for the
    caller to decide).
    """
    outcome = model.layout.apply(location, table, action)
    if not outcome.valid:
        return location, table, 0.0, False
    return outcome.location, outcome.table, model.primitive(location, outcome).duration, True
