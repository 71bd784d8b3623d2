"""Rule-based controllers to compare the learned policy with.

* ``fixed`` -- VIBRA's fixed authority (cleaning > assembly): while any cell holds trash (T or
  PT), go to the nearest such cell and clean it; then go to the nearest piece and assemble it.
* ``greedy`` -- the nearest piece next; clean it only if it needs it (PT), then assemble it.
  Trash that blocks nothing is left alone.

"Nearest" is the shortest moveTo duration from where the arm is; ties go to the lower cell.
Actions are in the :class:`Layout`'s encoding.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lvibra.cell.layout import Controller
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.modes import Solver
from lvibra.motion.model import MotionModel


def _nearest(model: MotionModel, location: int, candidates: list[int]) -> int:
    """moveTo the candidate cell reached fastest from ``location``."""
    times = np.asarray(model.move_s[location])[candidates]
    return model.layout.move_action(candidates[int(np.argmin(times))])


def _cells_holding(table: TableState, contents: tuple[Content, ...]) -> list[int]:
    return [i for i, c in enumerate(table.cells) if c in contents]


def fixed_controller(model: MotionModel) -> Controller:
    """VIBRA's fixed authority: clean everything dirty first, then assemble, nearest first."""
    layout = model.layout

    def act(location: int, table: TableState) -> int:
        here = layout.cell_at(location)
        dirty = _cells_holding(table, (Content.TRASH, Content.PIECE_TRASH))
        if dirty:
            return layout.clean_action if here in dirty else _nearest(model, location, dirty)
        pieces = _cells_holding(table, (Content.PIECE,))
        if not pieces:
            raise LvibraError(f"table {table} has no piece left to act on")
        return layout.assemble_action if here in pieces else _nearest(model, location, pieces)

    return act


def greedy_controller(model: MotionModel) -> Controller:
    """Nearest piece next; clean only the piece that needs it."""
    layout = model.layout

    def act(location: int, table: TableState) -> int:
        here = layout.cell_at(location)
        pieces = _cells_holding(table, (Content.PIECE, Content.PIECE_TRASH))
        if not pieces:
            raise LvibraError(f"table {table} has no piece left to act on")
        if here in pieces:
            return layout.clean_action if table.cells[here] == Content.PIECE_TRASH else layout.assemble_action
        return _nearest(model, location, pieces)

    return act


CONTROLLERS: dict[Solver, Callable[[MotionModel], Controller]] = {
    Solver.FIXED: fixed_controller, Solver.GREEDY: greedy_controller,
}
"""The rule-based solvers and the controller each builds for a motion model."""
