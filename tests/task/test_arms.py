"""The game for any number of arms through one code: a team of one against the one-arm
optimum, three arms (panda3 on 2x2) against an independent search, their bound, and the rules
that keep them apart at every moment of every planner's play."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lvibra.learning.solvers.closed_form import closed_form_plan
from lvibra.learning.solvers.team_bound import WorkBound, bound_for
from lvibra.learning.solvers.team_plan import greedy, plan_team
from lvibra.task.game import GameState, Team
from lvibra.task.play import trajectories
from tests.conftest import ArmDistance, model_for, team_for
from tests.task.test_game import _tables, _time_to_go

SOLVERS = ("exact", "greedy", "fixed", "one-arm")


@pytest.fixture(scope="module")
def three():
    return team_for(2, 2, "panda3")


def test_a_team_of_one_plans_the_one_arm_optimum_on_every_2x2_table():
    model = model_for("panda", 2, 2)
    team = Team.of(("arm0",), (model,), ())
    for table in _tables():
        plan = plan_team(team, table, "exact")
        assert plan.done and plan.total_s == pytest.approx(closed_form_plan(model, table).total_s, abs=1e-9), str(table)
        assert {a.action for a in plan.steps} <= {"move", "clean", "assemble"}  # nobody to wait for


def test_three_arms_exact_is_the_optimum_of_an_independent_search_and_the_bound_holds(three):
    assert three.n_arms == 3 and len(three.pairs) == 3
    assert isinstance(bound_for(three), WorkBound)
    bound = bound_for(three)
    tables = list(_tables())
    rng = np.random.default_rng(3)
    for index in rng.choice(len(tables), 12, replace=False):
        table = tables[index]
        values = _time_to_go(three, table)
        assert all(bound(state) <= ticks for state, ticks in values.items()), str(table)
        start = three.start(table)
        plan = plan_team(three, table, "exact")
        assert plan.done and start in values, str(table)
        assert round(plan.total_s / three.period) == values[start], str(table)
        for solver in SOLVERS[1:]:
            other = plan_team(three, table, solver)
            assert other.done, (solver, str(table), other.reason)
            assert other.total_s >= plan.total_s - 1e-9, (solver, str(table))


def _apart(team: Team, state: GameState) -> None:
    """No cell held by two arms; no two arms' current activities (rests included) conflict."""
    held = [set(team.held(a)) - {-1} for a in state.arms]
    for i, j in itertools.combinations(range(team.n_arms), 2):
        assert not held[i] & held[j], state
        assert not team.conflict_table(i, j)[state.arms[i].activity, state.arms[j].activity], state


def test_three_arms_never_share_a_cell_nor_run_conflicting_activities(three):
    for table in list(_tables())[::7]:
        for solver in ("exact", "greedy", "fixed"):
            plan = plan_team(three, table, solver)
            assert plan.done, (solver, str(table))
        # Through the game's own states, following the greedy rule.
        state = three.start(table)
        for _ in range(three.decision_limit()):
            if three.done(state):
                break
            state = three.settle(state)
            _apart(three, state)
            k = three.turn(state)
            if k is None:
                state, _ = three.advance(state)
                continue
            for action in np.flatnonzero(three.mask(state, k)):  # never a move to a held cell
                if action < three.layout.n_cells:
                    assert action not in three.held_by_others(state, k)
            state = three.decide(state, k, greedy(three, state, k, three.mask(state, k)))
        assert three.done(state), str(table)


def test_waits_end_when_an_activity_ends_and_nobody_waits_for_ever(three):
    # Three arms free at home over a table with one piece: the first takes it, the other two
    # may only wait (or have nothing), and time passes to its end.
    table = next(t for t in _tables() if sum(c != 0 for c in t.cells) == 1 and t.cells[0] == 1)
    state = three.start(table)
    first = three.options(state, 0)
    assert three.wait_action in first  # the next arm may act
    state = three.decide(state, 0, three.layout.move_action(0))
    assert three.turn(state) == 1 and three.options(state, 1) == (three.wait_action,)
    state = three.decide(state, 1, three.wait_action)
    assert three.options(state, 2) == (three.wait_action,)
    state = three.decide(state, 2, three.wait_action)
    after, dt = three.advance(state)
    assert dt == three.ticks(0, state.arms[0].activity)
    assert not any(a.waiting for a in after.arms) and three.turn(after) == 0


@pytest.mark.slow
def test_three_arms_planned_motions_keep_every_pair_apart(three):
    # Every pair's URDF collision geometries (coal, not lvibra's swept capsules) every 20 ms.
    from lvibra.motion.conflicts import CLEARANCE

    pairs = {p: ArmDistance(three, "panda3", p) for p in itertools.combinations(range(3), 2)}
    tables = list(_tables())
    for solver, index in zip(("exact", "greedy"), np.random.default_rng(6).choice(len(tables), 2, replace=False),
                             strict=True):
        paths = trajectories(three, plan_team(three, tables[index], solver))
        assert len(paths) == 3 and len({len(p.t) for p in paths}) == 1
        for (i, j), distance in pairs.items():
            closest = min(distance(paths[i].q[s], paths[j].q[s]) for s in range(0, len(paths[i].t), 20))
            assert closest >= CLEARANCE - 1e-6, (solver, i, j, closest)


def test_a_team_is_refused_without_one_name_per_arm_or_with_its_pairs_out_of_order(three):
    from lvibra.errors import ParameterError

    with pytest.raises(ParameterError, match="must be 3 distinct arm names"):
        Team.of(three.names[:2], three.models, three.pairs)
    with pytest.raises(ParameterError, match="must be 3 distinct arm names"):
        Team.of(("west", "west", "south"), three.models, three.pairs)
    with pytest.raises(ParameterError, match=r"the conflict tables of 3 arms are, in order"):
        Team.of(three.names, three.models, three.pairs[::-1])
