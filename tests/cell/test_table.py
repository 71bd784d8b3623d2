"""TableState: parsing the --table string and its base-4 encoding."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from lvibra.cell.layout import Layout, paper_q_table_size
from lvibra.cell.table import Content, TableState
from lvibra.errors import CellSpecError


def test_parse_is_row_major():
    table = TableState.parse("P,T;PT,*")
    assert table.cells == (Content.PIECE, Content.TRASH, Content.PIECE_TRASH, Content.EMPTY)
    assert str(table) == "P,T;PT,*"
    assert not table.done
    assert TableState.parse("T,*;*,T").done


@given(st.integers(1, 3), st.integers(1, 3), st.data())
def test_encode_decode_round_trip(rows, cols, data):
    index = data.draw(st.integers(0, 4 ** (rows * cols) - 1))
    table = TableState.decode(index, rows, cols)
    assert table.encode() == index
    assert TableState.parse(str(table), rows, cols) == table


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("P,X;*,*", r"cell \(0, 1\) is 'X'; allowed: \*, P, T, PT"),
        ("P,T;*", r"rows of different lengths \[1, 2\]"),
        ("P,T,*;*,*,*", r"is 2x3 but the grid is 2x2"),
    ],
)
def test_bad_table_strings(text, message):
    with pytest.raises(CellSpecError, match=message):
        TableState.parse(text, 2, 2)


def test_paper_q_table_size():
    # Paper section 6: N = 2 cells, C = 4, Na = 4 gives 128 entries.
    assert paper_q_table_size(2) == 128
    assert Layout(1, 2, stations=False).q_table_size() == 2 * 4**2 * 4
