"""The game of two arms and its planners on panda2's 2x2 grid: exact and its bound against an
independent search and against every other planner, arms that never touch or share a cell, the
plan's motion."""

from __future__ import annotations

import heapq
import itertools
from collections import defaultdict

import numpy as np
import pytest

from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.solvers.exact import solve_table
from lvibra.learning.solvers.team_bound import WorkBound, bound_for
from lvibra.learning.solvers.team_plan import plan_team
from lvibra.motion.conflicts import CLEARANCE, ConflictTable
from lvibra.task.game import GameState, Team
from lvibra.task.play import trajectories
from tests.conftest import ArmDistance, team_for

SOLVERS = ("exact", "greedy", "fixed", "one-arm")


@pytest.fixture(scope="module")
def team():
    return team_for(2, 2)


def _tables(n_cells: int = 4):
    for digits in itertools.product(range(4), repeat=n_cells):
        if any(IS_PIECE[d] for d in digits):
            yield TableState(2, 2, tuple(Content(d) for d in digits))


def _time_to_go(team: Team, table: TableState) -> dict[GameState, int]:
    """The least ticks from every state reachable from ``table`` to the end (states that
    cannot finish left out): every state reached by any allowed action, then Dijkstra backwards
    from the finished ones. No bound, no priority on the way out: a second search, independent
    of exact's A* (and safe where the arms can go round in circles)."""
    edges: dict[GameState, list[tuple[GameState, int]]] = {}
    stack = [team.start(table)]
    while stack:
        state = stack.pop()
        if state in edges:
            continue
        edges[state] = [] if team.done(state) else \
            [team.step(state, int(a)) for a in np.flatnonzero(team.mask(state, team.turn(state)))]
        stack += [nxt for nxt, _ in edges[state] if nxt not in edges]
    into = defaultdict(list)
    for state, out in edges.items():
        for nxt, dt in out:
            into[nxt].append((state, dt))
    order = itertools.count()
    queue = [(0, next(order), state) for state in edges if team.done(state)]
    to_go: dict[GameState, int] = {}
    while queue:
        ticks, _, state = heapq.heappop(queue)
        if state not in to_go:
            to_go[state] = ticks
            for before, dt in into[state]:
                heapq.heappush(queue, (ticks + dt, next(order), before))
    return to_go


@pytest.fixture(scope="module")
def to_go(team):
    """``_time_to_go`` of every table, computed once for the module's tests."""
    return {table: _time_to_go(team, table) for table in _tables()}


@pytest.mark.slow
def test_exact_is_the_optimum_of_an_independent_search_on_every_table(team, to_go):
    for table in _tables():
        plan = plan_team(team, table, "exact")
        assert plan.done, table
        assert round(plan.total_s / team.period) == to_go[table][team.start(table)], table


def test_exacts_bound_never_exceeds_the_time_to_go_of_any_state(team, to_go):
    # Every state the game reaches from any table: the start, and each arm mid-way through
    # whatever it may be doing when the other decides (finished states included: bound 0).
    # Both bounds: the weight-pair bound exact uses for two arms, and the work bound it uses
    # for any other number (tests/task/test_arms.py checks it on three arms).
    bound, work = bound_for(team), WorkBound(team)
    for table, values in to_go.items():
        for state, ticks in values.items():
            assert bound(state) <= ticks, (str(table), state)
            assert work(state) <= ticks, (str(table), state)


@pytest.mark.parametrize(("seed", "keep"), [(0, 0.3), (1, 0.6)])
def test_exact_and_its_bound_where_fewer_activities_conflict(team, seed, keep):
    # panda2 2x2 is nearly all conflicts (one weight pair); with a seeded share of its conflicts
    # kept, the arms work side by side in many ways and the bound has dozens of weight pairs.
    rng = np.random.default_rng(seed)
    conflicts = team.pairs[0].table & (rng.random(team.pairs[0].table.shape) < keep)
    thinned = Team.of(team.names, team.models, (ConflictTable(team.names, conflicts),))
    bound = bound_for(thinned)
    assert bound.n_weights > 10
    tables = list(_tables())
    for index in rng.choice(len(tables), 6, replace=False):
        values = _time_to_go(thinned, tables[index])
        assert all(bound(state) <= ticks for state, ticks in values.items()), str(tables[index])
        plan = plan_team(thinned, tables[index], "exact")
        start = thinned.start(tables[index])
        assert plan.done == (start in values)
        if plan.done:
            assert round(plan.total_s / thinned.period) == values[start], str(tables[index])


def test_options_are_the_mask(team):
    rng = np.random.default_rng(5)
    for table in list(_tables())[::9]:
        state = team.start(table)
        for _ in range(team.decision_limit()):
            if team.done(state):
                break
            k = team.turn(state)
            mask = team.mask(state, k)
            assert team.options(state, k) == tuple(int(a) for a in np.flatnonzero(mask))
            if not mask.any():
                break
            state, _ = team.step(state, int(rng.choice(np.flatnonzero(mask))))


@pytest.mark.slow
def test_exact_is_never_beaten_and_every_planner_finishes(team):
    worse = dict.fromkeys(SOLVERS, 0)
    for table in _tables():
        plans = {s: plan_team(team, table, s) for s in SOLVERS}
        for solver, plan in plans.items():
            assert plan.done, (solver, str(table), plan.reason)
            assert plans["exact"].total_s <= plan.total_s + 1e-9, (solver, str(table))
            worse[solver] += plan.total_s > plans["exact"].total_s + 1e-9
    # On 2x2 at 0.16 m the arms conflict in nearly every pair of activities, yet the second
    # arm still shortens some tables (bench/arms.py measures 3x2 and 3x3).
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
                from lvibra.learning.solvers.team_plan import greedy

                state = team.decide(state, k, greedy(team, state, k, team.mask(state, k)))


@pytest.mark.slow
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
        assert len(west.t) == len(east.t) and west.t[-1] == pytest.approx(max(plan.total_s, *(a.t1 for a in plan.steps)))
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
    with pytest.raises(LvibraError, match="unknown solver of several arms 'magic'"):
        plan_team(team, TableState.parse("P,*;*,P"), "magic")
