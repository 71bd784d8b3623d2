"""VIBRA's fixed authority and the greedy baseline."""

from __future__ import annotations

from lvibra.cell.table import TableState
from lvibra.learning.plan import run_controller
from lvibra.learning.solvers.baselines import fixed_controller, greedy_controller
from lvibra.learning.solvers.exact import solve_table


def test_fixed_cleans_every_trash_before_any_assemble(panda_model):
    for code in range(4**4):
        table = TableState.decode(code, 2, 2)
        if table.done:
            continue
        plan = run_controller(panda_model, table, fixed_controller(panda_model), "fixed")
        assert plan.done
        kinds = [s.action for s in plan.steps if s.action != "move"]
        dirty = sum(c in (2, 3) for c in table.cells)
        assert kinds[:dirty] == ["clean"] * dirty and "clean" not in kinds[dirty:]
        assert plan.steps[-1].table_after.cells.count(2) == 0  # no trash left


def test_greedy_leaves_lone_trash_and_never_beats_the_optimum(panda_model):
    for code in range(4**4):
        table = TableState.decode(code, 2, 2)
        if table.done:
            continue
        plan = run_controller(panda_model, table, greedy_controller(panda_model), "greedy")
        assert plan.done
        cleaned = [s.cell for s in plan.steps if s.action == "clean"]
        assert all(table.cells[int(c[1:])] == 3 for c in cleaned)  # only PT cells
        assert plan.total_s >= solve_table(panda_model, table).total_s - 1e-9


def test_a_controller_that_loops_is_stopped_and_says_so(panda_model):
    table = TableState.parse("P,*;*,*")
    shuttle = lambda location, t: 1 if location != 2 else 0  # c1, c0, c1, ... never assembles
    plan = run_controller(panda_model, table, shuttle, "shuttle")
    assert not plan.done and len(plan.steps) == 3  # home -> c1 -> c0 -> c1
    assert plan.reason == "shuttle goes round in a loop: after 3 actions it is back at c1 over [P,*;*,*]"
    assert plan.to_dict()["reason"] == plan.reason
