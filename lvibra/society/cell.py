"""CellState: the physical cell as the agents' primitives sense it.

Whoever runs the cell (the simulator's arm and people) keeps it current; the agents only read
it: the camera reads the table, the workers how far the arm is from each cell, the control
agent the arm's location and the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.errors import ParameterError


@dataclass
class CellState:
    """Where the arm is and what lies on the table, in the layout's encoding."""

    layout: Layout
    """The encoding of locations and actions."""
    move_s: np.ndarray = field(repr=False)
    """(L, N) seconds of moveTo(c_j) from location i: what "nearest" means to a worker."""
    location: int
    """The arm's location index; while it stands :attr:`off_path`, the location the move it
    gave up was heading to (what the control agent's policy takes for where the arm is)."""
    table: TableState
    off_path: np.ndarray | None = field(default=None, repr=False)
    """Where the arm stopped when its worker gave up a move between two locations [rad]; None
    at a location."""
    off_path_s: np.ndarray | None = field(default=None, repr=False)
    """(N,) seconds of the straight move from :attr:`off_path` to each cell."""

    def __post_init__(self) -> None:
        expected = (self.layout.n_locations, self.layout.n_cells)
        if self.move_s.shape != expected:
            raise ParameterError("move_s", f"has shape {self.move_s.shape}; the layout needs {expected}")

    def seconds_to(self, cell: int) -> float:
        """How long the arm takes to get to ``cell`` from where it is [s]: 0 there, the
        moveTo's duration from a location, the straight move's from off the path."""
        if self.off_path_s is not None:
            return float(self.off_path_s[cell])
        if self.location == self.layout.location_of(cell):
            return 0.0
        return float(self.move_s[self.location][cell])

    def arrive(self, location: int) -> None:
        """The arm is at ``location`` (on the path again)."""
        self.location, self.off_path, self.off_path_s = location, None, None


class ArmCell(CellState):
    """One arm of a cell several arms share: its own location, and the table of ``board`` (the
    cell everyone else sees), read and written through."""

    def __init__(self, layout: Layout, move_s: np.ndarray, location: int, board: CellState) -> None:
        self.board = board
        super().__init__(layout, move_s, location, board.table)

    @property  # type: ignore[override]
    def table(self) -> TableState:
        """The shared table."""
        return self.board.table

    @table.setter
    def table(self, table: TableState) -> None:
        self.board.table = table
