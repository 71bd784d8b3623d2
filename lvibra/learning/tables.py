"""What every action does in every state, as arrays: :meth:`Layout.apply` vectorised.

The effects on the table come from the content arrays of :mod:`lvibra.cell.table`
(``AFTER_ASSEMBLE``, ``PACKED``, ``AFTER_CLEAN``) and the locations from the :class:`Layout`,
so the tabulated MDP says what the scalar step says; ``tests/learning/test_mdp.py`` checks the
two against each other on every state and action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import AFTER_ASSEMBLE, AFTER_CLEAN, N_CONTENTS, PACKED, Content
from lvibra.errors import LvibraError

MAX_TABLE_STATES = 60_000_000
"""Largest number of (location, configuration) states an MDP table may hold (memory: about
26 bytes per state and action)."""


@dataclass(frozen=True, eq=False)
class Transitions:
    """The deterministic transitions of a layout over configurations ``configs``.

    Arrays over (location, configuration index, action), L x M x A; an invalid action leaves
    the state as it is.
    """

    configs: np.ndarray
    """(M,) sorted base-4 codes of the configurations covered."""
    digits: np.ndarray
    """(M, N) int8: the content digit of every cell in each configuration."""
    here: np.ndarray
    """(L, M) the content digit of the cell the arm is over (EMPTY at home and pack)."""
    next_location: np.ndarray
    """(L, M, A) location after each action."""
    next_code: np.ndarray
    """(L, M, A) base-4 code of the table after each action."""
    valid: np.ndarray
    """(L, A) the actions that do something at each location (Layout.valid_mask)."""


def all_configs(layout: Layout) -> np.ndarray:
    """(C^N,) every configuration code of the layout's table."""
    return np.arange(layout.n_configs, dtype=np.int64)


def tabulate(layout: Layout, configs: np.ndarray) -> Transitions:
    """The transitions of ``layout`` over the sorted configuration codes ``configs``."""
    configs = np.asarray(configs, dtype=np.int64)
    n, L, A, M = layout.n_cells, layout.n_locations, layout.n_actions, len(configs)
    if L * M > MAX_TABLE_STATES:
        raise LvibraError(
            f"{L} locations x {M:,} configurations = {L * M:,} states is more than the "
            f"{MAX_TABLE_STATES:,} a table may hold; use a smaller grid or a start table "
            "with fewer occupied cells"
        )
    powers = N_CONTENTS ** np.arange(n, dtype=np.int64)
    digits = (configs[:, None] // powers[None, :]) % N_CONTENTS  # (M, N)
    here = np.full((L, M), int(Content.EMPTY), dtype=np.int64)
    next_location = np.empty((L, M, A), dtype=np.int64)
    next_code = np.empty((L, M, A), dtype=np.int64)
    assemble, clean = layout.assemble_action, layout.clean_action
    for location in range(L):
        for j in range(n):
            next_location[location, :, layout.move_action(j)] = layout.location_of(j)
            next_code[location, :, layout.move_action(j)] = configs
        for work in (assemble, clean):
            next_location[location, :, work] = location
            next_code[location, :, work] = configs
        cell = layout.cell_at(location)
        if cell < 0:
            continue
        content = digits[:, cell]
        here[location] = content
        end = layout.pack_location if layout.stations else location
        next_location[location, :, assemble] = np.where(PACKED[content], end, location)
        next_code[location, :, assemble] = configs + (AFTER_ASSEMBLE[content] - content) * powers[cell]
        next_code[location, :, clean] = configs + (AFTER_CLEAN[content] - content) * powers[cell]
    valid = np.stack([layout.valid_mask(location) for location in range(L)])
    stay = ~valid[:, None, :]
    next_location = np.where(stay, np.arange(L)[:, None, None], next_location)
    next_code = np.where(stay, configs[None, :, None], next_code)
    return Transitions(configs, digits.astype(np.int8), here, next_location, next_code, valid)
