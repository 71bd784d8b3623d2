"""The two-arm game and its planners on panda2's 2x2 grid: exact against an independent search
and against every other planner, arms that never touch or share a cell, the plan's motion."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest

from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.exact import solve_table
from lvibra.learning.team_plan import plan_team, trajectories
from lvibra.motion.conflicts import CLEARANCE
from tests.conftest import ArmDistance, team_for

SOLVERS = ("exact", "greedy", "fixed", "one-arm")


@pytest.fixture(scope="module")
def team():
    return team_for(2, 2)


def _tables(n_cells: int = 4):
    for digits in itertools.product(range(4), repeat=n_cells):
        if any(IS_PIECE[d] for d in digits):
            yield TableState(2, 2, tuple(Content(d) for d in digits))


def _optimum(team, table) -> int:
    """Minimum makespan [ticks] by plain recursion over every allowed action (no bound, no
    priority queue): a second search, independent of exact's A*."""
    @functools.cache
    def best(state) -> float:
        if team.done(state):
            return 0
        k = team.turn(state)
        values = []
        for action in np.flatnonzero(team.mask(state, k)):
            nxt, dt = team.step(state, int(action))
            values.append(dt + best(nxt))
        return min(values, default=float("inf"))

    return best(team.start(table))


def test_exact_is_the_optimum_of_an_independent_search_on_every_table(team):
    for table in _tables():
        plan = plan_team(team, table, "exact")
        assert plan.done, table
        assert round(plan.total_s / team.period) == _optimum(team, table), table


def test_exact_is_never_beaten_and_every_planner_finishes(team):
    worse = {s: 0 for s in SOLVERS}
    for table in _tables():
        plans = {s: plan_team(team, table, s) for s in SOLVERS}
        for solver, plan in plans.items():
            assert plan.done, (solver, str(table), plan.reason)
            assert plans["exact"].total_s <= plan.total_s + 1e-9, (solver, str(table))
            worse[solver] += plan.total_s > plans["exact"].total_s + 1e-9
    # On 2x2 at 0.16 m the arms conflict in nearly every pair of activities, yet the second
    # arm still shortens some tables (bench/two_arm.py measures 3x3).
    assert worse["one-arm"] > 0


def test_one_arm_is_the_faster_arms_single_arm_optimum(team):
    for table in list(_tables())[::17]:
        alone = min(solve_table(m, table).total_s for m in team.models)
        assert plan_team(team, table, "one-arm").total_s == pytest.approx(alone, abs=1e-9)


def test_no_cell_is_ever_held_by_both_arms(team):
    for table in list(_tables())[::5]:
        for solver in ("exact", "greedy", "fixed"):
            state = team.start(table)
            plan = plan_team(team, table, solver)
            assert plan.done
            while not team.done(state):
                state = team.settle(state)
                k = team.turn(state)
                if k is None:
                    state, _ = team.advance(state)
                    continue
                held = [set(team.held(a)) - {-1} for a in state.arms]
                assert not held[0] & held[1]
                for action in np.flatnonzero(team.mask(state, k)):
                    if action < team.layout.n_cells:
                        assert action not in held[1 - k]
                # Follow the greedy rule to keep moving through states.
                from lvibra.learning.team_plan import greedy

                state = team.decide(state, k, greedy(team, state, k, team.mask(state, k)))


def test_planned_motions_keep_the_arms_apart(team):
    # Each arm's trajectory on one time base, checked every 20 ms with coal distances between
    # the two arms' URDF collision geometries (not lvibra's swept capsules).
    distance = ArmDistance(team)
    rng = np.random.default_rng(4)
    tables = list(_tables())
    for i, index in enumerate(rng.choice(len(tables), 3, replace=False)):
        solver = ("exact", "greedy", "fixed")[i % 3]
        plan = plan_team(team, tables[index], solver)
        west, east = trajectories(team, plan)
        assert len(west.t) == len(east.t) and west.t[-1] == pytest.approx(max(plan.total_s, max(a.t1 for a in plan.actions)))
        for path, model in ((west, team.models[0]), (east, team.models[1])):
            assert np.all(np.abs(path.qd) <= model.limits.velocity + 1e-6)
            assert np.allclose(path.q[0], model.location_q[0])
        closest = min(distance(west.q[j], east.q[j]) for j in range(0, len(west.t), 20))
        assert closest >= CLEARANCE - 1e-6, (solver, str(tables[index]), closest)


def test_the_game_refuses_what_its_rules_forbid(team):
    state = team.start(TableState.parse("P,*;*,P"))
    with pytest.raises(LvibraError, match="arm east is not free to decide now"):
        team.decide(state, 1, 0)
    with pytest.raises(LvibraError, match="west may not move c1 now"):
        team.decide(state, 0, 1)  # c1 is empty: not a target
    with pytest.raises(LvibraError, match="west may not assemble now"):
        team.decide(state, 0, team.layout.assemble_action)  # at home
    with pytest.raises(LvibraError, match="unknown two-arm solver 'magic'"):
        plan_team(team, TableState.parse("P,*;*,P"), "magic")
