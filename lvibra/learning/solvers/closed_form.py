"""The one-arm optimum in closed form, at any grid size.

Every successful assemble ends at the pack station, so once the first piece is packed every
piece ``c`` left costs the same whatever the order: the way from pack to ``c``, a clean if it
is a PT, and its assemble. Trash that blocks nothing is never worth its clean. What remains a
choice is the first piece: the one that minimises ``D(start -> c) - D(pack -> c)``.

``D`` is the fastest way between two locations over the moves of the motion model (a
Floyd-Warshall closure of moveTo(c)'s durations), so a move that is slower than two moves
through another cell is taken as the two; on the shipped cells no such detour is ever faster.
The result equals value iteration (:func:`lvibra.learning.solvers.exact.value_iteration`) in every
state tested (``tests/learning/test_closed_form.py``) and costs O(L^3 + N) instead of
O(L x 4^N), so it is the one-arm yardstick at 4x4 and beyond.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.mdp import ActionTimes
from lvibra.motion.model import MotionModel


@dataclass(frozen=True, eq=False)
class Distances:
    """The fastest ways between locations over the moves of a motion model."""

    layout: Layout
    seconds: np.ndarray
    """(L, L) the least time [s] from location i to location j over moves (only cells are
    entered by a move; a column of home or pack is +inf except on the diagonal)."""
    via: np.ndarray
    """(L, L) the location a fastest way from i to j enters first (-1 where none is needed)."""

    @classmethod
    def of(cls, layout: Layout, times: ActionTimes) -> Distances:
        """The Floyd-Warshall closure of ``times.move_s`` over ``layout``'s locations."""
        L = layout.n_locations
        d = np.full((L, L), np.inf)
        cells = layout.cell_locations
        d[:, cells] = times.move_s
        np.fill_diagonal(d, 0.0)
        nxt = np.where(np.isfinite(d), np.arange(L)[None, :], -1)
        for k in cells:  # only a cell can be passed through on the way
            through = d[:, k:k + 1] + d[k:k + 1, :]
            better = through < d - 1e-12
            d = np.where(better, through, d)
            nxt = np.where(better, nxt[:, k:k + 1], nxt)
        np.fill_diagonal(nxt, -1)
        return cls(layout, d, nxt)

    def path(self, start: int, end: int) -> list[int]:
        """The locations a fastest way from ``start`` to ``end`` enters, ``end`` last."""
        out: list[int] = []
        here = start
        while here != end:
            here = int(self.via[here, end])
            if here < 0:
                raise LvibraError(f"no way from location {start} to location {end}")
            out.append(here)
        return out


@dataclass(frozen=True)
class ClosedFormPlan:
    """The minimum task time and one optimal action sequence from a state."""

    total_s: float
    """Minimum task time [s]."""
    actions: tuple[int, ...]
    """Action indices in the Layout's encoding."""
    first: int
    """The cell of the first piece (-1 when the task is done already)."""


def piece_costs(times: ActionTimes, dist: Distances, cells: np.ndarray) -> np.ndarray:
    """(..., N) what each piece costs once the arm is at pack [s] (0 for a cell without one):
    the way there, a clean for a PT, and its assemble. ``cells``: (..., N) content digits."""
    pack = dist.seconds[dist.layout.pack_location, dist.layout.cell_locations]
    work = pack + times.assemble_s + np.where(cells == Content.PIECE_TRASH, times.clean_s, 0.0)
    return np.where((cells == Content.PIECE) | (cells == Content.PIECE_TRASH), work, 0.0)


def optimal_time(times: ActionTimes, dist: Distances, location: np.ndarray | int, cells: np.ndarray) -> np.ndarray:
    """The minimum task time [s] from the arm at ``location`` over ``cells`` ((..., N) content
    digits; a batch of states at once): every piece from pack, the first from where the arm is."""
    cells = np.asarray(cells)
    layout = dist.layout
    pieces = (cells == Content.PIECE) | (cells == Content.PIECE_TRASH)
    total = piece_costs(times, dist, cells).sum(axis=-1)
    start = dist.seconds[np.asarray(location)][..., layout.cell_locations]  # (..., N)
    pack = dist.seconds[layout.pack_location, layout.cell_locations]
    gain = np.where(pieces, start - pack, np.inf).min(axis=-1, initial=np.inf)
    return np.where(pieces.any(axis=-1), total + np.where(np.isfinite(gain), gain, 0.0), 0.0)


def closed_form_plan(model: MotionModel, table: TableState, location: int | None = None) -> ClosedFormPlan:
    """The optimum of ``table`` with the arm at ``location`` (default: home), in closed form."""
    layout, times = model.layout, ActionTimes.of(model)
    if len(table.cells) != layout.n_cells:
        raise LvibraError(f"table {table} has {len(table.cells)} cells but the grid has {layout.n_cells}")
    dist = Distances.of(layout, times)
    here = layout.start_location if location is None else location
    cells = np.array([int(c) for c in table.cells])
    pieces = [c for c in range(layout.n_cells) if cells[c] in (Content.PIECE, Content.PIECE_TRASH)]
    if not pieces:
        return ClosedFormPlan(0.0, (), -1)
    pack_row = dist.seconds[layout.pack_location]
    first = min(pieces, key=lambda c: (dist.seconds[here, layout.location_of(c)] - pack_row[layout.location_of(c)], c))
    order = [first] + [c for c in pieces if c != first]
    actions: list[int] = []
    for c in order:
        target = layout.location_of(c)
        actions += [layout.move_action(layout.cell_at(loc)) for loc in dist.path(here, target)]
        if cells[c] == Content.PIECE_TRASH:
            actions.append(layout.clean_action)
        actions.append(layout.assemble_action)
        here = layout.pack_location
    total = float(optimal_time(times, dist, layout.start_location if location is None else location, cells))
    return ClosedFormPlan(total, tuple(actions), first)
