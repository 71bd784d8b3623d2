"""CellState: the physical cell as the agents' primitives sense it.

Whoever runs the cell (the simulator's arm and people) keeps it current; the agents only read
it: the camera reads the table, the workers the arm's location, the control agent both.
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
    """The arm's location index."""
    table: TableState

    def __post_init__(self) -> None:
        expected = (self.layout.n_locations, self.layout.n_cells)
        if self.move_s.shape != expected:
            raise ParameterError("move_s", f"has shape {self.move_s.shape}; the layout needs {expected}")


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
