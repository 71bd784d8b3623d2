"""What every action does in every state, as arrays: :meth:`Layout.apply` vectorised.

Every entry is :meth:`Layout.effect` (the one statement of what an action does, which
:meth:`Layout.apply` is for one table) over all configurations at once, so the tabulated MDP
says what the scalar step says; ``tests/learning/test_mdp.py`` checks the
two against each other on every state and action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import Content, config_digits, digit_value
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


def check_size(layout: Layout, n_configs: int) -> None:
    """LvibraError, before anything is allocated, when ``n_configs`` configurations at every
    location of ``layout`` are more states than a table may hold."""
    L = layout.n_locations
    if L * n_configs > MAX_TABLE_STATES:
        raise LvibraError(
            f"{L} locations x {n_configs:,} configurations = {L * n_configs:,} states is more than the "
            f"{MAX_TABLE_STATES:,} a table may hold; use a smaller grid or a start table "
            "with fewer occupied cells"
        )


def all_configs(layout: Layout) -> np.ndarray:
    """(C^N,) every configuration code of the layout's table (checked against the table
    size first)."""
    check_size(layout, layout.n_configs)
    return np.arange(layout.n_configs, dtype=np.int64)


def tabulate(layout: Layout, configs: np.ndarray) -> Transitions:
    """The transitions of ``layout`` over the sorted configuration codes ``configs``."""
    configs = np.asarray(configs, dtype=np.int64)
    n, L, A, M = layout.n_cells, layout.n_locations, layout.n_actions, len(configs)
    check_size(layout, M)
    digits = config_digits(configs, n)  # (M, N)
    here = np.full((L, M), int(Content.EMPTY), dtype=np.int64)
    next_location = np.empty((L, M, A), dtype=np.int64)
    next_code = np.empty((L, M, A), dtype=np.int64)
    for location in range(L):
        cell = layout.cell_at(location)
        if cell >= 0:
            here[location] = digits[:, cell]
        for action in range(A):
            next_location[location, :, action], after, _ = layout.effect(location, action, here[location])
            change = 0 if cell < 0 else digit_value(cell, after - here[location])
            next_code[location, :, action] = configs + change
    valid = layout.valid_masks()
    return Transitions(configs, digits.astype(np.int8), here, next_location, next_code, valid)
