"""The start tables a policy is evaluated on: every table with a piece, or a seeded sample."""

from __future__ import annotations

import numpy as np

from lvibra.cell.table import N_CONTENTS, Content, TableState
from lvibra.errors import ParameterError

ALL = "all"
"""``tables=ALL``: every table with at least one piece."""
MAX_ALL_CELLS = 12
"""Grids up to this many cells can be evaluated on all their tables (4^12 = 16.8 M)."""


def parse_tables(text: str | int) -> int | str:
    """``all`` or a count >= 1 (the CLI's --tables)."""
    if isinstance(text, int) and not isinstance(text, bool):
        value = text
    elif str(text).strip().lower() == ALL:
        return ALL
    else:
        try:
            value = int(str(text))
        except ValueError:
            raise ParameterError("tables", f"must be 'all' or a count of tables, not {text!r}") from None
    if value < 1:
        raise ParameterError("tables", f"must be 'all' or a count >= 1, not {value}")
    return value


def evaluation_tables(rows: int, cols: int, tables: int | str, seed: int = 0) -> np.ndarray:
    """(T, rows * cols) cell contents (Content values) of the tables to evaluate on.

    ``all``: every table with a piece, in the order of :meth:`TableState.encode`. A count:
    that many tables drawn by ``numpy.random.default_rng([seed, rows, cols])``, every cell
    uniform over *, P, T, PT; a draw without a piece gets a P in its first cell. The draw is
    made once, here, so how the tables are later split up changes nothing."""
    n = rows * cols
    tables = parse_tables(tables)
    if tables == ALL:
        if n > MAX_ALL_CELLS:
            raise ParameterError("tables", f"all on {rows}x{cols} is {N_CONTENTS}^{n} tables; give a count instead")
        codes = np.arange(N_CONTENTS**n, dtype=np.int64)
        cells = (codes[:, None] // N_CONTENTS ** np.arange(n, dtype=np.int64)) % N_CONTENTS
    else:
        cells = np.random.default_rng([seed, rows, cols]).integers(0, N_CONTENTS, (int(tables), n))
        cells[~_has_piece(cells), 0] = Content.PIECE
    return cells[_has_piece(cells)].astype(np.int8)


def _has_piece(cells: np.ndarray) -> np.ndarray:
    return np.isin(cells, [Content.PIECE, Content.PIECE_TRASH]).any(axis=1)


def table_of(rows: int, cols: int, cells: np.ndarray) -> TableState:
    return TableState(rows, cols, tuple(Content(int(c)) for c in cells))
