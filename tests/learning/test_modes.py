"""Modes are StrEnums; a value is accepted as the member or its string, or refused naming the
library's parameter and the valid values."""

from __future__ import annotations

import pytest

from lvibra.errors import ParameterError
from lvibra.learning.modes import Architecture, QInit, Reward, ShapingName, Solver, choose


@pytest.mark.parametrize("kind", [Reward, Solver, QInit, ShapingName, Architecture])
def test_member_or_string(kind):
    for member in kind:
        assert choose(kind, member, "x") is member
        assert choose(kind, member.value, "x") is member
        assert str(member) == member.value


def test_unknown_value_names_the_parameter_and_the_choices():
    with pytest.raises(ParameterError, match=r"^solver 'magic' is unknown; use one of: exact, closed-form, greedy, fixed, policy, one-arm$") as info:
        choose(Solver, "magic", "solver")
    assert (info.value.parameter, info.value.detail) == ("solver", "'magic' is unknown; use one of: exact, closed-form, greedy, fixed, policy, one-arm")
    with pytest.raises(ParameterError, match=r"^shaping 'mine' is unknown; use one of: text, table1$"):
        choose(ShapingName, "mine", "shaping")
