"""Rule-based controllers to compare the learned policy with.

* ``fixed`` -- VIBRA's fixed authority (cleaning > assembly): while any cell holds trash (T or
  PT), go to the nearest such cell and clean it; then go to the nearest piece and assemble it.
* ``greedy`` -- the nearest piece next; clean it only if it needs it (PT), then assemble it.
  Trash that blocks nothing is left alone.

"Nearest" is the shortest moveTo duration from where the arm is; ties go to the lower cell.
"""

from __future__ import annotations

import numpy as np

from lvibra.cell.layout import Controller
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError


def _nearest(model, location: int, candidates: list[int]) -> int:
    times = np.asarray(model.move_s[location])[candidates]
    return candidates[int(np.argmin(times))]


def fixed_controller(model) -> Controller:
    """VIBRA's fixed authority: clean everything dirty first, then assemble, nearest first."""
    n = model.n_cells

    def act(location: int, table: TableState) -> int:
        here = location - 1 if 1 <= location <= n else -1
        dirty = [i for i, c in enumerate(table.cells) if c in (Content.TRASH, Content.PIECE_TRASH)]
        if dirty:
            return n + 1 if here in dirty else _nearest(model, location, dirty)
        pieces = [i for i, c in enumerate(table.cells) if c == Content.PIECE]
        if not pieces:
            raise LvibraError(f"table {table} has no piece left to act on")
        return n if here in pieces else _nearest(model, location, pieces)

    return act


def greedy_controller(model) -> Controller:
    """Nearest piece next; clean only the piece that needs it."""
    n = model.n_cells

    def act(location: int, table: TableState) -> int:
        here = location - 1 if 1 <= location <= n else -1
        pieces = [i for i, c in enumerate(table.cells) if c in (Content.PIECE, Content.PIECE_TRASH)]
        if not pieces:
            raise LvibraError(f"table {table} has no piece left to act on")
        if here in pieces:
            return n + 1 if table.cells[here] == Content.PIECE_TRASH else n
        return _nearest(model, location, pieces)

    return act


CONTROLLERS = {"fixed": fixed_controller, "greedy": greedy_controller}
