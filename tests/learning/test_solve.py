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
    with pytest.raises(ParameterError, match=r"^solver 'magic' is unknown; use one of: exact, closed-form, greedy, fixed, policy, one-arm$"):
        plan_table(spec, panda_model, table, "magic")
    with pytest.raises(ParameterError, match=r"^policy is needed by the policy solver") as info:
        plan_table(spec, panda_model, table, "policy")
    assert info.value.parameter == "policy"
    with pytest.raises(ParameterError, match=r"^policy is only used by the policy solver, not by greedy$"):
        plan_table(spec, panda_model, table, "greedy", "p.npz")
    for solver in ("exact", "fixed"):  # no solver but the policy one silently ignores a policy file
        with pytest.raises(ParameterError, match=rf"^policy is only used by the policy solver, not by {solver}$"):
            plan_table(spec, panda_model, table, solver, "p.npz")
    with pytest.raises(ParameterError, match="not by exact"):  # even for a table with nothing to do
        plan_table(spec, panda_model, TableState.parse("*,T;*,*"), "exact", "p.npz")


def test_controller_for_greedy_or_a_policy_file(panda_model, tmp_path):
    from lvibra.learning.solve import controller_for
    from lvibra.learning.solvers.baselines import greedy_controller

    spec = load_cell("panda")
    table = TableState.parse("PT,T;P,*")
    greedy = controller_for(spec, panda_model, "greedy")
    reference = greedy_controller(panda_model)
    assert all(greedy(loc, table) == reference(loc, table) for loc in range(panda_model.layout.n_locations))
    with pytest.raises(Exception, match="does not exist"):
        controller_for(spec, panda_model, tmp_path / "none.npz")
