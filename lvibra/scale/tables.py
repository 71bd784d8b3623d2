"""The start tables a policy is evaluated on: every table with a piece, or a seeded sample."""

from __future__ import annotations

import numpy as np

from lvibra.cell.table import N_CONTENTS, Content, TableState
from lvibra.errors import ParameterError

ALL = "all"
"""``tables=ALL``: every table with at least one piece."""
MAX_ALL_CELLS = 10
"""Grids up to this many cells can be evaluated on all their tables (4^10 = 1.05 M)."""
MAX_TABLES = 10_000_000
"""The most seeded tables one evaluation draws."""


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
    if not 1 <= value <= MAX_TABLES:
        raise ParameterError("tables", f"must be 'all' or a count in [1, {MAX_TABLES:,}], not {value}")
    return value


def evaluation_tables(rows: int, cols: int, tables: int | str, seed: int = 0) -> np.ndarray:
    """(T, rows * cols) cell contents (Content values) of the tables to evaluate on.

    ``all``: every table with a piece, in the order of :meth:`TableState.encode`. A count:
    that many tables drawn by ``numpy.random.default_rng([seed, rows, cols])``, every cell
    uniform over *, P, T, PT; a draw without a piece gets a P in its first cell. The draw is
    made once, here, so how the tables are later split up changes nothing."""
    n = rows * cols
    tables = parse_tables(tables)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError("seed", f"must be a whole number >= 0, not {seed!r}")
    if tables == ALL:
        if n > MAX_ALL_CELLS:
            raise ParameterError("tables", f"all on {rows}x{cols} is {N_CONTENTS}^{n} tables, more than lvibra "
                                 f"evaluates at once; give a count (at most {MAX_TABLES:,})")
        codes = np.arange(N_CONTENTS**n, dtype=np.int32)
        cells = np.empty((len(codes), n), dtype=np.int8)
        for i in range(n):  # digit i of the base-4 code: cell i's content
            cells[:, i] = (codes // N_CONTENTS**i) % N_CONTENTS
    else:
        cells = np.random.default_rng([int(seed), rows, cols]).integers(0, N_CONTENTS, (int(tables), n), dtype=np.int8)
        cells[~_has_piece(cells), 0] = Content.PIECE
    return cells[_has_piece(cells)]


def _has_piece(cells: np.ndarray) -> np.ndarray:
    return np.asarray(np.isin(cells, [Content.PIECE, Content.PIECE_TRASH]).any(axis=1))


def table_of(rows: int, cols: int, cells: np.ndarray) -> TableState:
    return TableState(rows, cols, tuple(Content(int(c)) for c in cells))
