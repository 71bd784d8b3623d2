"""The one-arm cell MDP as pure, jit-compiled array functions (for the compact learner).

The same MDP as :mod:`lvibra.learning.mdp` (the effects are :meth:`Layout.effect`'s, the
durations the motion model's), written over fixed-shape arrays so that thousands of episodes
step at once under ``jax.vmap`` with no Python per step. Several grid sizes share one batch:
every size is padded to ``n_max`` cells, and locations and actions use one padded encoding:

* locations: ``0`` home, ``1 .. n_max`` the cells, ``n_max + 1`` the pack station;
* actions: ``c < n_max`` moveTo(c), ``n_max`` assemble, ``n_max + 1`` clean.

A grid of ``N < n_max`` cells uses the first ``N``; the others are always empty and never
offered. :func:`padded_location` and :func:`padded_action` map a :class:`Layout`'s encoding to
this one. ``tests/learning/test_jax_cell.py`` checks, step for step on random rollouts, that
this environment gives the next state and the reward the tabulated MDP gives.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import AFTER_ASSEMBLE, AFTER_CLEAN, Content
from lvibra.errors import LvibraError
from lvibra.learning.mdp import ActionTimes

EMPTY, PIECE, TRASH, PIECE_TRASH = (int(c) for c in Content)


class CellArrays(NamedTuple):
    """The durations [s] of every grid size of a batch, padded to ``n_max`` cells (a pytree)."""

    move: jax.Array
    """(K, n_max + 2, n_max) moveTo(c) from each padded location."""
    assemble: jax.Array
    """(K, n_max) a successful assemble at each cell (it ends at pack)."""
    assemble_fail: jax.Array
    """(K, n_max) a failed assemble attempt."""
    clean: jax.Array
    """(K, n_max) a clean."""
    invalid: jax.Array
    """(K,) what an action that does nothing costs (the MDP's ActionTimes.invalid_cost_s)."""
    live: jax.Array
    """(K, n_max) bool: the cells that exist on each grid."""
    step_limit: jax.Array
    """(K,) int: the most actions of an episode (the Layout's step limit)."""
    enter: jax.Array
    """(K, n_max) the fastest move into each cell from anywhere else [s] (for :func:`bound`)."""

    @property
    def n_max(self) -> int:
        """Cells of the largest grid (the padded width)."""
        return int(self.live.shape[1])

    @property
    def n_actions(self) -> int:
        """Actions in the padded encoding: n_max moves, assemble, clean."""
        return self.n_max + 2


class CellState(NamedTuple):
    """One episode's state (a pytree; a batch of them has a leading axis)."""

    size: jax.Array
    """() int32: which grid of the CellArrays (an index into K)."""
    location: jax.Array
    """() int32: padded location."""
    cells: jax.Array
    """(n_max,) int32 content digits."""


def padded_location(layout: Layout, location: int, n_max: int) -> int:
    """A Layout location in the padded encoding (pack moves to ``n_max + 1``)."""
    return n_max + 1 if location == layout.pack_location else location


def padded_action(layout: Layout, action: int, n_max: int) -> int:
    """A Layout action in the padded encoding (assemble and clean move to ``n_max``, ``n_max + 1``)."""
    return action if action < layout.n_cells else n_max + (action - layout.n_cells)


def layout_action(layout: Layout, action: int, n_max: int) -> int:
    """The inverse of :func:`padded_action` (LvibraError for a move to a padding cell)."""
    if action < n_max:
        if action >= layout.n_cells:
            raise LvibraError(f"padded action {action} moves to a cell the {layout.rows}x{layout.cols} grid lacks")
        return action
    return layout.n_cells + (action - n_max)


def cell_arrays(layouts: Sequence[Layout], times: Sequence[ActionTimes], n_max: int | None = None) -> CellArrays:
    """The padded arrays of several grids (one Layout and ActionTimes each)."""
    if not layouts or len(layouts) != len(times):
        raise LvibraError("cell_arrays needs one ActionTimes per layout, and at least one layout")
    n_max = max(layout.n_cells for layout in layouts) if n_max is None else n_max
    K = len(layouts)
    move = np.zeros((K, n_max + 2, n_max))
    assemble, fail, clean = (np.zeros((K, n_max)) for _ in range(3))
    live = np.zeros((K, n_max), dtype=bool)
    for k, (layout, t) in enumerate(zip(layouts, times)):
        n = layout.n_cells
        if n > n_max or not layout.stations:
            raise LvibraError(f"grid {layout.rows}x{layout.cols} does not fit {n_max} padded cells of a kinematic cell")
        rows = [padded_location(layout, loc, n_max) for loc in range(layout.n_locations)]
        move[k, rows, :n] = t.move_s
        assemble[k, :n], fail[k, :n], clean[k, :n] = t.assemble_s, t.assemble_fail_s, t.clean_s
        live[k, :n] = True
    enter = np.zeros((K, n_max))
    for k, (layout, t) in enumerate(zip(layouts, times)):
        into = t.move_s.copy()
        into[layout.cell_locations, np.arange(layout.n_cells)] = np.inf  # a move into a cell comes from elsewhere
        enter[k, : layout.n_cells] = into.min(axis=0)
    invalid = np.array([t.invalid_cost_s for t in times])
    limit = np.array([layout.step_limit for layout in layouts])
    f = jnp.float32
    return CellArrays(jnp.asarray(move, f), jnp.asarray(assemble, f), jnp.asarray(fail, f), jnp.asarray(clean, f),
                      jnp.asarray(invalid, f), jnp.asarray(live), jnp.asarray(limit, jnp.int32), jnp.asarray(enter, f))


def here_of(arrays: CellArrays, location: jax.Array) -> jax.Array:
    """The cell the arm is over (-1 at home or pack)."""
    cell = location - 1
    return jnp.where((cell >= 0) & (cell < arrays.n_max), cell, -1)


def valid_mask(arrays: CellArrays, state: CellState) -> jax.Array:
    """(A,) the actions that do something (Layout.valid_mask, padded)."""
    here = here_of(arrays, state.location)
    moves = arrays.live[state.size] & (jnp.arange(arrays.n_max) != here)
    at_cell = here >= 0
    return jnp.concatenate([moves, jnp.stack([at_cell, at_cell])])


def offered_mask(arrays: CellArrays, state: CellState) -> jax.Array:
    """(A,) the actions the learner chooses among: those that can change the table (the camera
    shows what lies where). A move goes to a cell that holds something, assemble is offered at
    a P and clean at a T or PT. Every optimal plan is made of these."""
    here = here_of(arrays, state.location)
    content = jnp.where(here >= 0, state.cells[jnp.maximum(here, 0)], EMPTY)
    valid = valid_mask(arrays, state)
    moves = valid[: arrays.n_max] & (state.cells != EMPTY)
    work = jnp.stack([content == PIECE, (content == TRASH) | (content == PIECE_TRASH)])
    return jnp.concatenate([moves, valid[arrays.n_max:] & work])


def bound(arrays: CellArrays, state: CellState) -> jax.Array:
    """A lower bound of the time still needed [s] (CellMDP.remaining_bound's): every piece's
    assemble, a clean for each PT, and the fastest move into every piece cell the arm is not
    over."""
    k = state.size
    piece = (state.cells == PIECE) | (state.cells == PIECE_TRASH)
    away = jnp.arange(arrays.n_max) != here_of(arrays, state.location)
    work = arrays.assemble[k] + jnp.where(state.cells == PIECE_TRASH, arrays.clean[k], 0.0)
    return jnp.sum(jnp.where(piece, work + jnp.where(away, arrays.enter[k], 0.0), 0.0))


def done(state: CellState) -> jax.Array:
    """No cell holds a piece (P or PT)."""
    return ~jnp.any((state.cells == PIECE) | (state.cells == PIECE_TRASH))


_AFTER_ASSEMBLE = jnp.asarray(AFTER_ASSEMBLE, jnp.int32)
_AFTER_CLEAN = jnp.asarray(AFTER_CLEAN, jnp.int32)


def step(arrays: CellArrays, state: CellState, action: jax.Array) -> tuple[CellState, jax.Array]:
    """One action: the next state and the reward (minus the action's duration [s]).

    The effect is :meth:`Layout.effect`'s: moveTo takes the arm over the cell, assemble at a P
    packs it (the arm ends at pack) and elsewhere is a failed attempt, clean wipes the trash
    off; an action that does nothing leaves the state and costs ``arrays.invalid``.
    """
    n = arrays.n_max
    k = state.size
    here = here_of(arrays, state.location)
    at = jnp.maximum(here, 0)
    content = state.cells[at]
    valid = valid_mask(arrays, state)[action]
    is_move, is_assemble = action < n, action == n
    packs = content == PIECE
    move_s = arrays.move[k, state.location, jnp.minimum(action, n - 1)]
    work_s = jnp.where(is_assemble, jnp.where(packs, arrays.assemble[k, at], arrays.assemble_fail[k, at]),
                       arrays.clean[k, at])
    seconds = jnp.where(valid, jnp.where(is_move, move_s, work_s), arrays.invalid[k])
    after = jnp.where(is_assemble, _AFTER_ASSEMBLE[content], _AFTER_CLEAN[content])
    new_cells = jnp.where(valid & ~is_move, state.cells.at[at].set(after), state.cells)
    new_location = jnp.where(is_move, action + 1, jnp.where(is_assemble & packs, n + 1, state.location))
    new_location = jnp.where(valid, new_location, state.location)
    return CellState(k, new_location.astype(jnp.int32), new_cells), -seconds


def random_cells(key: jax.Array, arrays: CellArrays, size: jax.Array) -> jax.Array:
    """(n_max,) a random table of grid ``size`` with at least one piece.

    Each episode draws how crowded its table is: a cell is empty with a probability drawn in
    [0, 0.75), else P, T or PT alike, so sparse and full tables are both learned from.
    """
    k_empty, k_cells, k_fix = jax.random.split(key, 3)
    p_empty = jax.random.uniform(k_empty, (), maxval=0.75)
    u = jax.random.uniform(k_cells, (2, arrays.n_max))
    filled = u[0] >= p_empty
    cells = jnp.where(filled, 1 + jnp.floor(u[1] * 3).astype(jnp.int32).clip(0, 2), EMPTY)
    cells = jnp.where(arrays.live[size], cells, EMPTY)
    n_live = jnp.sum(arrays.live[size])
    pick = jax.random.randint(k_fix, (), 0, n_live)
    has_piece = jnp.any((cells == PIECE) | (cells == PIECE_TRASH))
    return jnp.where(has_piece, cells, cells.at[pick].set(PIECE))


def reset(key: jax.Array, arrays: CellArrays) -> CellState:
    """A new episode: a random grid size of the batch, a random table, the arm at home."""
    k_size, k_cells = jax.random.split(key)
    size = jax.random.randint(k_size, (), 0, arrays.live.shape[0])
    return CellState(size.astype(jnp.int32), jnp.int32(0), random_cells(k_cells, arrays, size))
