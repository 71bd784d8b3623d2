"""TableState: what lies on each cell (``*``, ``P``, ``T``, ``PT``), parsed and encoded."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum
from typing import TypeVar

import numpy as np

from lvibra.errors import CellSpecError


class Content(IntEnum):
    """What a cell holds. The integer is the cell's digit in the base-4 state encoding."""

    EMPTY = 0
    """``*``: nothing."""
    PIECE = 1
    """``P``: a clean piece, ready to pack."""
    TRASH = 2
    """``T``: trash (unwanted objects, loose edges)."""
    PIECE_TRASH = 3
    """``PT``: a piece that must be cleaned before packing."""

    @property
    def symbol(self) -> str:
        """The paper's symbol for this content."""
        return _SYMBOLS[self]


_SYMBOLS = {Content.EMPTY: "*", Content.PIECE: "P", Content.TRASH: "T", Content.PIECE_TRASH: "PT"}
_BY_SYMBOL = {s: c for c, s in _SYMBOLS.items()}
N_CONTENTS = len(Content)
"""C, the number of configurations of one cell."""

# What the arm's actions do to a cell's content, indexed by the content's digit. These two
# arrays are the one statement of the table effects: the scalar step, the tabulated MDP and the
# simulated arm all read them.
AFTER_ASSEMBLE = np.array([Content.EMPTY, Content.EMPTY, Content.TRASH, Content.PIECE_TRASH], dtype=np.int8)
"""Content after an assemble: a clean piece is taken away; anything else stays (a failed
attempt: the gripper closes on nothing, or on a dirty piece it must not pack)."""
PACKED = np.arange(N_CONTENTS) != AFTER_ASSEMBLE
"""(C,) True where an assemble succeeds (takes a piece to the pack station)."""
AFTER_CLEAN = np.array([Content.EMPTY, Content.PIECE, Content.EMPTY, Content.PIECE], dtype=np.int8)
"""Content after a clean: trash is wiped off (T -> *, PT -> P); * and P stay."""
IS_PIECE = np.array([False, True, False, True])
"""(C,) True for the contents that still hold a piece (P, PT): the task is done without them."""


def config_digits(codes: np.ndarray, n_cells: int) -> np.ndarray:
    """(M, N) the content digit of every cell in each base-4 configuration code (cell i is
    digit i, the least significant first): :meth:`TableState.encode` undone, vectorised."""
    powers = N_CONTENTS ** np.arange(n_cells, dtype=np.int64)
    return (np.asarray(codes, dtype=np.int64)[:, None] // powers[None, :]) % N_CONTENTS


Digit = TypeVar("Digit", int, np.ndarray)


def digit_value(cell: int, digit: Digit) -> Digit:
    """What content digit ``digit`` at cell ``cell`` adds to a configuration code."""
    return digit * N_CONTENTS**cell


def after_assemble(content: Content) -> Content:
    """A cell's content after an assemble there (see :data:`AFTER_ASSEMBLE`)."""
    return Content(int(AFTER_ASSEMBLE[content]))


def after_clean(content: Content) -> Content:
    """A cell's content after a clean there (see :data:`AFTER_CLEAN`)."""
    return Content(int(AFTER_CLEAN[content]))


class Deed(StrEnum):
    """What a person does at a cell: put down a piece, trash, or both, or take all away."""

    PIECE = "P"
    TRASH = "T"
    PIECE_TRASH = "PT"
    REMOVE = "remove"

    def after(self, content: Content) -> Content:
        """A cell's content after this deed: ``remove`` empties it; putting something down
        adds to what is there (trash on a piece makes PT)."""
        if self is Deed.REMOVE:
            return Content.EMPTY
        return Content(int(content) | int(_BY_SYMBOL[self.value]))


@dataclass(frozen=True)
class TableState:
    """The content of every cell, row-major."""

    rows: int
    cols: int
    cells: tuple[Content, ...]

    def __post_init__(self) -> None:
        if len(self.cells) != self.rows * self.cols:
            raise CellSpecError(
                f"a {self.rows}x{self.cols} table has {self.rows * self.cols} cells, "
                f"got {len(self.cells)}"
            )

    @classmethod
    def parse(cls, text: str, rows: int | None = None, cols: int | None = None) -> TableState:
        """Parse ``"P,T;PT,*"``: rows separated by ``;``, cells by ``,``.

        ``rows``/``cols``, when given, are the grid the table must match.
        """
        if not isinstance(text, str):
            raise CellSpecError(f"a table is a string such as \"P,T;PT,*\", not {type(text).__name__}")
        lines = [line.strip() for line in text.strip().split(";")]
        grid = [[cell.strip().upper() for cell in line.split(",")] for line in lines]
        widths = {len(r) for r in grid}
        if len(widths) != 1:
            raise CellSpecError(
                f"table {text!r} has rows of different lengths {sorted(widths)}; every row "
                "needs the same number of cells"
            )
        for r, line in enumerate(grid):
            for c, symbol in enumerate(line):
                if symbol not in _BY_SYMBOL:
                    raise CellSpecError(
                        f"table {text!r}: cell ({r}, {c}) is {symbol!r}; allowed: *, P, T, PT"
                    )
        if (rows is not None and len(grid) != rows) or (cols is not None and widths != {cols}):
            raise CellSpecError(
                f"table {text!r} is {len(grid)}x{widths.pop()} but the grid is {rows}x{cols}; "
                "give one row per grid row (';') and one cell per column (',')"
            )
        return cls(len(grid), len(grid[0]), tuple(_BY_SYMBOL[s] for line in grid for s in line))

    def __str__(self) -> str:
        return ";".join(
            ",".join(self.cells[r * self.cols + c].symbol for c in range(self.cols))
            for r in range(self.rows)
        )

    @property
    def done(self) -> bool:
        """True when no cell holds a piece (trash may remain)."""
        return not any(IS_PIECE[c] for c in self.cells)

    def with_cell(self, index: int, content: Content) -> TableState:
        """The same table with cell ``index`` holding ``content``."""
        cells = list(self.cells)
        cells[index] = content
        return TableState(self.rows, self.cols, tuple(cells))

    def encode(self) -> int:
        """Base-4 index of this configuration, cell 0 the least significant digit."""
        return sum(int(digit_value(i, int(c))) for i, c in enumerate(self.cells))

    @classmethod
    def decode(cls, index: int, rows: int, cols: int) -> TableState:
        """Inverse of :meth:`encode`."""
        n = rows * cols
        if not 0 <= index < N_CONTENTS**n:
            raise CellSpecError(f"table index {index} is outside [0, {N_CONTENTS**n})")
        return cls(rows, cols, tuple(Content((index // N_CONTENTS**i) % N_CONTENTS) for i in range(n)))

    @classmethod
    def random(cls, rows: int, cols: int, rng: np.random.Generator) -> TableState:
        """A uniformly drawn table with at least one piece (a clean piece is put on a random
        cell when the draw has none)."""
        cells = rng.integers(0, N_CONTENTS, rows * cols)
        if not np.any((cells == Content.PIECE) | (cells == Content.PIECE_TRASH)):
            cells[rng.integers(rows * cols)] = Content.PIECE
        return cls(rows, cols, tuple(Content(int(c)) for c in cells))

