"""TopView: the cell seen from above as an RGB image (the env's ``rgb_array`` render).

Drawn with NumPy alone (no figure backend): the same state gives the same bytes. World x points
up the image (away from the robot), world y to the left, as seen looking down with z towards
the viewer. What is drawn: the floor, the table, each cell as a square in its content's colour
(:data:`CONTENT_RGB`), the pack station's bin, the robot's base, and a disc where the tool is
(the arm's location: home, over a cell, or at pack; the tool positions of the motion model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.spec import CellSpec
from lvibra.cell.table import Content, TableState
from lvibra.motion.model import MotionModel

PIXELS_PER_M = 400.0
"""Image scale [px/m]: a 0.12 m cell pitch is 48 px."""
MARGIN_M = 0.05
"""Floor shown around everything drawn [m]."""
BASE_RADIUS_M = 0.06
"""Radius of the disc drawn at the robot's base [m]."""
CELL_FILL = 0.84
"""Side of a cell's square as a fraction of the pitch (the gaps show the table)."""
ARM_RADIUS = 0.18
"""Radius of the tool's disc as a fraction of the pitch."""

CONTENT_RGB: dict[Content, tuple[int, int, int]] = {
    Content.EMPTY: (235, 235, 225),
    Content.PIECE: (40, 160, 70),
    Content.TRASH: (130, 80, 40),
    Content.PIECE_TRASH: (230, 150, 20),
}
"""Colour of a cell's square by its content: ``*`` off-white, ``P`` green, ``T`` brown,
``PT`` amber."""
FLOOR_RGB = (50, 50, 55)
TABLE_RGB = (190, 170, 130)
PACK_RGB = (60, 100, 200)
BASE_RGB = (110, 110, 125)
ARM_RGB = (220, 30, 30)


@dataclass(frozen=True, eq=False)
class TopView:
    """The static picture of one cell and where to draw its cells and the tool."""

    background: np.ndarray
    """(H, W, 3) uint8: floor, table, bin and base, without cells or tool."""
    origin: tuple[float, float]
    """World (x, y) of the top-left pixel's corner [m]."""
    cell_boxes: tuple[tuple[slice, slice], ...]
    """(rows, cols) of each cell's square in the image, cell order."""
    tool_masks: tuple[np.ndarray, ...]
    """(H, W) bool: the tool's disc at each location, the Layout's location order."""

    @classmethod
    def of(cls, model: MotionModel, spec: CellSpec | None = None) -> TopView:
        """The view of ``model``'s cell. ``spec`` (the cell file the model was built from) gives
        the table's outline, the pitch and the bin's size; without it the table is drawn as
        the grid's footprint with half a pitch around it and the bin one pitch wide."""
        layout = model.layout
        xy = np.asarray(model.location_xyz)[:, :2]
        cells = xy[layout.cell_locations]
        pitch = spec.grid.pitch if spec is not None else _pitch(cells)
        if spec is not None:
            centre, size = np.asarray(spec.table.center), np.asarray(spec.table.size)
            table = (centre - size / 2, centre + size / 2)
            bin_half = np.asarray(spec.pack.bin_size[:2]) / 2
        else:
            table = (cells.min(axis=0) - pitch, cells.max(axis=0) + pitch)
            bin_half = np.full(2, pitch / 2)
        base = np.asarray(model.base_pose[:2], dtype=float)
        pack = xy[layout.pack_location]
        low = np.min([table[0], pack - bin_half, base - BASE_RADIUS_M, xy.min(axis=0)], axis=0) - MARGIN_M
        high = np.max([table[1], pack + bin_half, base + BASE_RADIUS_M, xy.max(axis=0)], axis=0) + MARGIN_M
        shape = (int(np.ceil((high[0] - low[0]) * PIXELS_PER_M)), int(np.ceil((high[1] - low[1]) * PIXELS_PER_M)))
        view = cls(np.empty((*shape, 3), np.uint8), (float(high[0]), float(high[1])), (), ())
        image = view.background
        image[:] = FLOOR_RGB
        image[view.box(*table)] = TABLE_RGB
        image[view.box(pack - bin_half, pack + bin_half)] = PACK_RGB
        image[view.disc(base, BASE_RADIUS_M)] = BASE_RGB
        half = CELL_FILL * pitch / 2
        boxes = tuple(view.box(c - half, c + half) for c in cells)
        masks = tuple(view.disc(p, ARM_RADIUS * pitch) for p in xy)
        return cls(image, view.origin, boxes, masks)

    def pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the pixel that shows world point (``x``, ``y``) [m]."""
        return int((self.origin[0] - x) * PIXELS_PER_M), int((self.origin[1] - y) * PIXELS_PER_M)

    def box(self, low, high) -> tuple[slice, slice]:
        """The image slices of the world rectangle from ``low`` to ``high`` ((x, y) [m])."""
        r0, c0 = self.pixel(high[0], high[1])
        r1, c1 = self.pixel(low[0], low[1])
        return slice(max(r0, 0), r1 + 1), slice(max(c0, 0), c1 + 1)

    def disc(self, centre, radius: float) -> np.ndarray:
        """(H, W) bool: the pixels within ``radius`` [m] of world point ``centre`` ((x, y) [m])."""
        rows, cols = self.background.shape[:2]
        r, c = self.pixel(centre[0], centre[1])
        rr, cc = np.ogrid[:rows, :cols]
        return (rr - r) ** 2 + (cc - c) ** 2 <= max(radius * PIXELS_PER_M, 3.0) ** 2

    def draw(self, location: int, table: TableState) -> np.ndarray:
        """(H, W, 3) uint8: the cell with ``table``'s contents and the tool at ``location``
        (an index in the Layout's encoding)."""
        image = self.background.copy()
        for box, content in zip(self.cell_boxes, table.cells):
            image[box] = CONTENT_RGB[content]
        image[self.tool_masks[location]] = ARM_RGB
        return image


def _pitch(cells: np.ndarray) -> float:
    """The distance between neighbouring cell centres [m] (0.1 m for a one-cell grid)."""
    if len(cells) < 2:
        return 0.1
    gaps = np.linalg.norm(cells[:, None] - cells[None, :], axis=-1)
    return float(np.min(gaps[gaps > 1e-9]))
