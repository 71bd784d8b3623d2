"""Fixtures: the boxes a cell file puts on the world, for collision checks and for drawing.

The table, every arm's pack bin and a part's slot on every cell of the grid, each an axis-
aligned box in the world frame. The collision world checks the arm against these boxes; the
browser replay draws them; users can draw them with their own tools.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.grid import Grid
from lvibra.cell.layout import cell_name
from lvibra.cell.spec import CellSpec, PackSpec

TABLE = "table"
PACK_BIN = "pack bin"


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the world frame."""

    name: str
    """``table``, ``pack bin``, ``pack bin of <arm>`` or ``part c<j>``."""
    size: tuple[float, float, float]
    """Extent along world x, y, z [m]."""
    center: tuple[float, float, float]
    """Centre in the world frame [m]."""

    @property
    def top(self) -> float:
        """z of the top face [m]."""
        return self.center[2] + self.size[2] / 2


def _box(name: str, size: tuple[float, ...] | np.ndarray, center: tuple[float, ...] | np.ndarray) -> Box:
    sx, sy, sz = (float(v) for v in size)
    cx, cy, cz = (float(v) for v in center)
    return Box(name, (sx, sy, sz), (cx, cy, cz))


def table_box(spec: CellSpec) -> Box:
    """The table: its top face at ``table.height``."""
    t = spec.table
    return _box(TABLE, (*t.size, t.thickness), (*t.center, t.height - t.thickness / 2))


def bin_box(spec: CellSpec, station: PackSpec, name: str = PACK_BIN) -> Box:
    """A pack station's bin, standing on the table under the pack pose."""
    return _box(name, station.bin_size,
                (station.position[0], station.position[1], spec.table.height + station.bin_size[2] / 2))


def part_boxes(spec: CellSpec) -> tuple[Box, ...]:
    """A part's box on every cell, in cell order (``part c0``, ``part c1``, ...): a piece, or
    trash, lying on the table at the cell centre."""
    size = spec.grid.part_size
    return tuple(_box(f"part {cell_name(i)}", size, center + np.array([0.0, 0.0, size[2] / 2]))
                 for i, center in enumerate(Grid.from_spec(spec).centers))


def fixture_boxes(spec: CellSpec) -> tuple[Box, ...]:
    """Everything an arm must not touch: the table, its pack bin, the other arms' pack bins
    (``pack bin of <arm>``) and the part on every cell."""
    bins = [bin_box(spec, spec.pack)]
    bins += [bin_box(spec, station, f"{PACK_BIN} of {arm}") for arm, station in spec.other_bins]
    return (table_box(spec), *bins, *part_boxes(spec))


__all__ = ["PACK_BIN", "TABLE", "Box", "bin_box", "fixture_boxes", "part_boxes", "table_box"]
