"""The exact search of the arms within a budget: with room it proves the same minimum as
``exact`` on every 2x2 table; on a budget too small for a proof its plan is finished, no later
than greedy's, and its bound is at most the exact minimum, so the two bracket it."""

from __future__ import annotations

import itertools
import math

import pytest

from lvibra.errors import ParameterError
from lvibra.learning.solvers.team_anytime import anytime
from lvibra.learning.solvers.team_plan import exact, fixed, greedy
from lvibra.learning.team_learner import piece_tables
from lvibra.task.play import run
from tests.conftest import team_for

pytestmark = pytest.mark.slow  # the panda2 2x2 game, and 240 tables planned three ways

TOLERANCE = 2e-9
"""Two makespans in seconds rounded to 1e-9 each."""


@pytest.fixture(scope="module")
def team():
    return team_for(2, 2)


@pytest.fixture(scope="module")
def minima(team):
    return {table: exact(team, table) for table in piece_tables(2, 2)}


def test_with_room_it_proves_the_exact_minimum_on_every_2x2_table(team, minima):
    for table, best in minima.items():
        plan = anytime(team, table, time_limit_s=60)
        assert plan.done and plan.optimal, table
        assert abs(plan.total_s - best.total_s) <= TOLERANCE and plan.lower_bound_s == plan.total_s, table


@pytest.mark.parametrize("states", [3, 30, 300])
def test_within_a_small_budget_the_plan_and_the_bound_bracket_the_minimum(team, minima, states):
    unproven = 0
    for table, best in itertools.islice(minima.items(), 0, None, 4):
        plan = anytime(team, table, time_limit_s=60, max_states=states)
        greedy_s = run(team, table, greedy, "greedy").total_s
        assert plan.done and plan.lower_bound_s is not None, table
        assert plan.lower_bound_s <= best.total_s + TOLERANCE <= plan.total_s + 2 * TOLERANCE, table
        assert plan.total_s <= greedy_s + TOLERANCE, table  # its first incumbent is greedy's play
        assert plan.optimal == (plan.lower_bound_s >= plan.total_s), table
        # The plan replays as the game plays it: every arm's actions in order, none overlapping.
        for arm in ("west", "east"):
            steps = [s for s in plan.steps if s.arm == arm]
            assert all(a.t1 <= b.t0 + TOLERANCE for a, b in itertools.pairwise(steps)), table
        unproven += not plan.optimal
    if states == 3:
        assert unproven > 0  # a budget that small leaves proofs out: the bound is what it gives


def test_the_plays_it_starts_from_are_the_chooser_it_is_given(team, minima):
    differ = 0
    for table, best in itertools.islice(minima.items(), 0, None, 4):
        rule = run(team, table, fixed, "fixed")
        plan = anytime(team, table, time_limit_s=60, max_states=1, chooser=fixed, solver="fixed")
        assert plan.solver == "fixed" and plan.done
        assert best.total_s - TOLERANCE <= plan.total_s <= rule.total_s + TOLERANCE, table  # never worse than its rule
        differ += abs(plan.total_s - anytime(team, table, time_limit_s=60, max_states=1).total_s) > TOLERANCE
    assert differ > 0  # fixed's plays, not greedy's: on some tables the two incumbents differ


def test_a_clock_past_its_deadline_stops_at_the_next_look(team, minima):
    ticks = iter([0.0, *[1e9] * 10_000])
    table = max(minima, key=lambda t: minima[t].total_s)  # the longest task: no quick proof
    plan = anytime(team, table, time_limit_s=1.0, clock=lambda: next(ticks))
    assert plan.done and plan.lower_bound_s is not None and not plan.optimal  # stopped before its proof
    assert plan.lower_bound_s <= minima[table].total_s + TOLERANCE <= plan.total_s + 2 * TOLERANCE
    assert next(ticks) == 1e9 and len(list(ticks)) == 10_000 - 2  # read at the start and at its first look
    assert anytime(team, table, time_limit_s=60).optimal  # on a clock that runs as clocks do, the proof


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, math.inf, 1e9])
def test_a_time_limit_out_of_range_is_refused(team, limit):
    with pytest.raises(ParameterError, match=r"time_limit_s = .* is invalid: .*seconds > 0, at most 604800"):
        anytime(team, piece_tables(2, 2)[0], time_limit_s=limit)
