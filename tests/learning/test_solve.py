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


def test_plan_cell_plans_one_arm_over_its_mdp_and_several_in_their_game(panda_model):
    """plan_cell on any cell: on one arm, plan_table's plan and that plan's trajectory; on two,
    the game's exact plan (A*) and each arm's trajectory from lvibra.task.play."""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.learning.solve import plan_cell
    from lvibra.learning.solvers.team_plan import exact
    from lvibra.task.play import trajectories
    from tests.conftest import team_for

    spec, table = load_cell("panda"), TableState.parse("PT,T;P,*")
    plan, team, paths = plan_cell(spec, table, "exact")
    assert plan.to_dict() == plan_table(spec, panda_model, table, "exact").to_dict()
    assert team.n_arms == 1 and len(paths) == 1 and paths[0].duration == pytest.approx(plan.total_s, abs=1e-3)
    two, start = load_shared_cell("panda2", 2, 2), TableState.parse("P,T;PT,P")
    plan, team, paths = plan_cell(two, start, Solver.EXACT)
    best = exact(team_for(2, 2), start)
    assert plan.to_dict() == best.to_dict() and all(s.arm in team.names for s in plan.steps)
    assert [p.q.tolist() for p in paths] == [p.q.tolist() for p in trajectories(team_for(2, 2), best)]
    with pytest.raises(ParameterError, match=r"^policy is needed by the policy solver"):
        plan_cell(two, start, "policy")  # before any build
