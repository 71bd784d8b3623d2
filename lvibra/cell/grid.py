"""Grid geometry: where the cells are and how locations are named."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.spec import CellSpec


@dataclass(frozen=True)
class Grid:
    """The cells of a cell file's grid, in row-major order."""

    rows: int
    cols: int
    centers: np.ndarray
    """(N, 3) centre of each cell on the table top, world frame [m]."""

    @classmethod
    def from_spec(cls, spec: CellSpec) -> Grid:
        """Cell centres of ``spec``'s grid: rows along +x, columns along +y."""
        g = spec.grid
        centers = np.empty((g.rows * g.cols, 3))
        for r in range(g.rows):
            for c in range(g.cols):
                centers[r * g.cols + c] = (
                    g.center[0] + (r - (g.rows - 1) / 2) * g.pitch,
                    g.center[1] + (c - (g.cols - 1) / 2) * g.pitch,
                    spec.table.height,
                )
        return cls(g.rows, g.cols, centers)

    @property
    def n_cells(self) -> int:
        """Number of cells N."""
        return self.rows * self.cols

    @property
    def layout(self) -> Layout:
        """The encoding of this grid's locations and actions."""
        return Layout(self.rows, self.cols)

    @property
    def cell_names(self) -> list[str]:
        """``["c0", ..., "c{N-1}"]``."""
        return list(self.layout.cell_names)

    @property
    def locations(self) -> list[str]:
        """Every arm location: ``home``, the cells, ``pack``."""
        return list(self.layout.locations)
