"""plan_table: one entry point for every solver; bad parameters are named as the library
spells them."""

from __future__ import annotations

import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.errors import ParameterError
from lvibra.learning.modes import Solver
from lvibra.learning.solve import plan_table


def test_solver_by_enum_or_string(panda_model):
    spec, table = load_cell("panda"), TableState.parse("PT,T;P,*")
    for solver in (Solver.EXACT, Solver.GREEDY, Solver.FIXED):
        assert plan_table(spec, panda_model, table, solver).to_dict() == \
            plan_table(spec, panda_model, table, solver.value).to_dict()
    done = plan_table(spec, panda_model, TableState.parse("T,*;*,*"), "exact")
    assert done.done and done.steps == ()


def test_bad_parameters(panda_model):
    spec, table = load_cell("panda"), TableState.parse("P,T;*,*")
    with pytest.raises(ParameterError, match=r"^solver 'magic' is unknown; use one of: exact, greedy, fixed, policy$"):
        plan_table(spec, panda_model, table, "magic")
    with pytest.raises(ParameterError, match=r"^policy is needed by the policy solver") as info:
        plan_table(spec, panda_model, table, "policy")
    assert info.value.parameter == "policy"
    with pytest.raises(ParameterError, match=r"^policy is only used by the policy solver, not by greedy$"):
        plan_table(spec, panda_model, table, "greedy", "p.npz")
