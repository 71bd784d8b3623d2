"""Authority modes: the enum and its parsing; the fixed structure's ranking."""

from __future__ import annotations

import pytest

from lvibra.errors import ParameterError
from lvibra.society.authority import CAMERA, MANIPULATOR, Authority, fixed_authority


def test_authority_parses_the_member_and_its_string():
    assert Authority.parse("fixed") is Authority.FIXED
    assert Authority.parse(Authority.DYNAMIC) is Authority.DYNAMIC
    assert [a.value for a in Authority] == ["fixed", "dynamic"]


def test_an_unknown_authority_names_the_parameter_and_the_choices():
    with pytest.raises(ParameterError, match="^authority 'random' is unknown; use fixed or dynamic$") as info:
        Authority.parse("random")
    assert info.value.parameter == "authority"


def test_fixed_authority_ranks_collision_over_cleaning_over_assembly():
    s = fixed_authority()
    assert s.ranking(MANIPULATOR) == ["collision", "cleaning", "assembly"]
    assert not s.outranks(CAMERA, "collision", "camera")  # the camera is shared
