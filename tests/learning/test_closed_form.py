"""The closed-form one-arm optimum against value iteration (an independent exact solver)."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.table import Content, TableState
from lvibra.learning.mdp import ActionTimes, time_mdp
from lvibra.learning.modes import Solver
from lvibra.learning.plan import execute
from lvibra.learning.solvers.closed_form import Distances, closed_form_plan, optimal_time
from lvibra.learning.solvers.exact import solve_table, value_iteration
from tests.conftest import model_for


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_equals_value_iteration_in_every_state_of_2x2(cell):
    model = model_for(cell, 2, 2)
    mdp = time_mdp(model)
    v = value_iteration(mdp).v.reshape(mdp.n_locations, mdp.n_configs)
    times = ActionTimes.of(model)
    dist = Distances.of(mdp.layout, times)
    for location in range(mdp.n_locations):
        closed = optimal_time(times, dist, np.full(mdp.n_configs, location), mdp.digits)
        np.testing.assert_allclose(closed, -v[location], rtol=0, atol=1e-9)


def test_plan_executes_to_its_time_on_every_2x2_table():
    model = model_for("panda", 2, 2)
    for code in range(4**4):
        table = TableState.decode(code, 2, 2)
        plan = closed_form_plan(model, table)
        executed = execute(model, table, plan.actions, Solver.CLOSED_FORM)
        assert executed.done
        assert executed.total_s == pytest.approx(plan.total_s, abs=1e-9)
        # no trash that blocks nothing is cleaned, every PT is
        cleaned = sum(1 for s in executed.steps if s.action == "clean")
        assert cleaned == sum(c == Content.PIECE_TRASH for c in table.cells)


@pytest.mark.slow
def test_equals_value_iteration_on_random_3x3_tables():
    model = model_for("panda", 3, 3)
    rng = np.random.default_rng(7)
    for _ in range(25):
        cells = rng.integers(0, 4, 9)
        cells[rng.integers(9)] = rng.choice([Content.PIECE, Content.PIECE_TRASH])
        table = TableState(3, 3, tuple(Content(int(c)) for c in cells))
        exact = solve_table(model, table)
        plan = closed_form_plan(model, table)
        assert plan.total_s == pytest.approx(exact.total_s, abs=1e-9)
        assert execute(model, table, plan.actions, Solver.CLOSED_FORM).total_s == pytest.approx(exact.total_s, abs=1e-9)


def test_a_detour_is_taken_when_it_is_faster():
    model = model_for("panda", 2, 2)
    times = ActionTimes.of(model)
    slow = times.move_s.copy()
    layout = model.layout
    slow[layout.home_location, 3] = 100.0  # home -> c3 made slow: going through c0 is faster
    detour = ActionTimes(slow, times.assemble_s, times.assemble_fail_s, times.clean_s)
    dist = Distances.of(layout, detour)
    through = [slow[0, k] + slow[layout.location_of(k), 3] for k in range(3)]
    best = int(np.argmin(through))
    assert dist.seconds[0, layout.location_of(3)] == pytest.approx(min(through), abs=1e-12)
    assert dist.path(0, layout.location_of(3)) == [layout.location_of(best), layout.location_of(3)]
