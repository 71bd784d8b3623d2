"""The paper's shapings: one value per case, looked up by content."""

from __future__ import annotations

import pytest

from lvibra.cell.table import Content
from lvibra.errors import ParameterError
from lvibra.learning.modes import ShapingName
from lvibra.learning.shaping import SHAPINGS, shaping_named


def test_shapings_by_name_and_content():
    assert list(SHAPINGS) == list(ShapingName)
    text = shaping_named("text")
    assert text is SHAPINGS[ShapingName.TEXT] and text.name is ShapingName.TEXT
    assemble, clean = text.assemble_by_content, text.clean_by_content
    assert assemble[Content.PIECE] == text.assemble_piece and assemble[Content.PIECE_TRASH] == text.assemble_piece_trash
    assert assemble[Content.EMPTY] == assemble[Content.TRASH] == text.assemble_trash_or_empty
    assert clean[Content.PIECE_TRASH] == text.clean_piece_trash and clean[Content.TRASH] == text.clean_trash
    assert clean[Content.EMPTY] == clean[Content.PIECE] == text.clean_piece_or_empty
    with pytest.raises(ParameterError, match=r"^shaping 'mine' is unknown"):
        shaping_named("mine")
