"""The exact optimum: value iteration against an independent Dijkstra search."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from lvibra.cell.table import TableState
from lvibra.learning.mdp import step, time_mdp
from lvibra.learning.plan import execute
from lvibra.learning.solvers.exact import solve_table, value_iteration
from tests.conftest import model_for


def dijkstra(model, table: TableState) -> float:
    """Minimum task time by uniform-cost search over (location, table) with the step rule."""
    start = (0, table)
    best = {start: 0.0}
    frontier = [(0.0, 0, start)]
    counter = 1
    while frontier:
        cost, _, (location, t) = heapq.heappop(frontier)
        if cost > best[(location, t)]:
            continue
        if t.done:
            return cost
        for a in range(model.layout.n_actions):
            loc2, t2, seconds, valid, *_ = step(model, location, t, a)
            if not valid or (loc2, t2) == (location, t):
                continue
            new = cost + seconds
            if new < best.get((loc2, t2), np.inf) - 1e-12:
                best[(loc2, t2)] = new
                heapq.heappush(frontier, (new, counter, (loc2, t2)))
                counter += 1
    raise AssertionError("no plan finishes")


@pytest.mark.slow
def test_value_iteration_equals_dijkstra_on_every_2x2_table(panda_model):
    mdp = time_mdp(panda_model)
    solution = value_iteration(mdp)
    for code in range(4**4):
        table = TableState.decode(code, 2, 2)
        expected = 0.0 if table.done else dijkstra(panda_model, table)
        assert -solution.v[mdp.state(0, table)] == pytest.approx(expected, abs=1e-9), str(table)


@pytest.mark.parametrize("text", ["PT,T,*;P,*,T;*,PT,*", "P,*,*;*,*,*;*,*,P", "T,T,T;T,PT,T;T,T,T"])
def test_reachable_solver_on_3x3_tables_equals_dijkstra_and_executes(text):
    model = model_for("panda", 3, 3)
    table = TableState.parse(text, 3, 3)
    plan = solve_table(model, table)
    assert plan.total_s == pytest.approx(dijkstra(model, table), abs=1e-9)
    executed = execute(model, table, plan.actions, "exact")
    assert executed.done and executed.total_s == pytest.approx(plan.total_s, abs=1e-9)


def test_optimum_leaves_trash_that_blocks_nothing(panda_model):
    plan = execute(panda_model, TableState.parse("T,P;T,T"), solve_table(panda_model, TableState.parse("T,P;T,T")).actions, "exact")
    assert [s.action for s in plan.steps] == ["move", "assemble"]
