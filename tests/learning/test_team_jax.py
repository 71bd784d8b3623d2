"""The JAX game of the arms (:mod:`lvibra.learning.neural.team_jax`) against Team, the owner of the
rules: over seeded random plays on panda2 2x2 and 3x2 and panda3 2x2 (three arms; actions drawn
uniformly among Team's mask),
the jitted turn, mask, step, ticks and done equal Team's, one state at a time at every third
decision and as one vmapped batch at every decision (all the different states met)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

import jax
import numpy as np
import pytest

from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.neural import team_jax as tj
from lvibra.learning.team_learner import piece_tables
from lvibra.task.game import GameState, Team
from tests.conftest import team_for

pytestmark = pytest.mark.slow  # the two-arm game on 3x2 (a cold build of its conflicts) and jitted plays

# Jitted once for the module (a compile per grid, as the shapes differ).
_turn, _mask, _step, _start = jax.jit(tj.turn), jax.jit(tj.mask), jax.jit(tj.step), jax.jit(tj.start)

GRIDS = {
    # grid, games, seed, the rules the plays must meet (else agreeing on them proves nothing).
    # 3x2 is the grid the two-arm simulation tests build too (one cold build for both).
    "2x2": ((2, 2), 150, 0, ("wait passes the turn",)),
    "3x2": ((3, 2), 60, 1, ("wait passes the turn", "backs off", "goes home", "both activities end together")),
    "panda3 2x2": ((2, 2, "panda3"), 60, 2, ("wait passes the turn", "backs off", "goes home")),
}


class Decision(NamedTuple):
    """One decision of a Team play and what Team.step made of it."""

    state: GameState
    arm: int
    allowed: np.ndarray
    action: int
    after: GameState
    ticks: int


@dataclass
class Plays:
    """Seeded random plays of one grid, recorded with Team alone."""

    team: Team
    jt: tj.JaxTeam
    decisions: list[Decision] = field(default_factory=list)
    seen: Counter[str] = field(default_factory=Counter)
    """How often each rule came into play."""


def _note_rules(team: Team, decision: Decision, seen: Counter[str]) -> None:
    """Count the rules this decision met; replay Team.step with Team's public parts to see
    its advances."""
    state, k, allowed = decision.state, decision.arm, decision.allowed
    here = team.layout.cell_at(state.arms[k].location)
    seen["wait passes the turn"] += bool(allowed[team.wait_action]
                                         and all(a.left == 0 for j, a in enumerate(state.arms) if j != k))
    seen["goes home"] += bool(allowed[team.home_action])
    seen["backs off"] += bool(here >= 0 and state.table[here] != Content.EMPTY and allowed[: team.layout.n_cells].any())
    s, advances = team.decide(state, k, decision.action), 0
    while team.turn(s) is None and not team.done(s):
        ends = [a.left for a in s.arms if a.left > 0]
        seen["both activities end together"] += len(ends) > 1 and ends.count(min(ends)) > 1
        s, _ = team.advance(s)
        advances += 1
    seen["most advances in a step"] = max(seen["most advances in a step"], advances)


def _play(grid: tuple[int, int] | tuple[int, int, str], games: int, seed: int) -> Plays:
    team = team_for(*grid)
    plays = Plays(team, tj.JaxTeam.of(team))
    rng = np.random.default_rng(seed)
    for _ in range(games):
        state = team.start(TableState.random(team.layout.rows, team.layout.cols, rng))
        for _ in range(team.decision_limit()):
            k = team.turn(state)
            allowed = team.mask(state, k)
            if not allowed.any():
                plays.seen["locked"] += 1
                break
            action = int(rng.choice(np.flatnonzero(allowed)))
            after, ticks = team.step(state, action)
            decision = Decision(state, k, allowed, action, after, ticks)
            plays.decisions.append(decision)
            _note_rules(team, decision, plays.seen)
            state = after
            if team.done(state):
                break
    return plays


@pytest.fixture(scope="module", params=list(GRIDS))
def plays(request):
    grid, games, seed, _ = GRIDS[request.param]
    return _play(grid, games, seed)


def test_the_plays_meet_every_rule_and_need_one_advance_at_most(plays, request):
    rules = GRIDS[request.node.callspec.params["plays"]][3]
    assert len(plays.decisions) > 1000
    for rule in rules:
        assert plays.seen[rule] > 0, (rule, plays.seen)
    # team_jax.step advances time at most once per step; Team's loop never needs more.
    assert plays.seen["most advances in a step"] == 1


def test_start_and_converters_agree_with_team(plays):
    team, jt = plays.team, plays.jt
    for d in plays.decisions[:200]:
        assert tj.from_jax(tj.to_jax(d.state)) == d.state
        start = team.start(team.table_of(d.state))
        assert tj.from_jax(_start(jt, np.array(d.state.table))) == start


ONE_AT_A_TIME = 3
"""The unbatched jitted functions are checked at every third decision (one dispatch each, some
1 000 per grid); the vmapped batch below checks every decision, and every action from it."""


def test_jitted_mask_and_step_equal_teams_one_state_at_a_time(plays):
    jt = plays.jt
    for d in plays.decisions[::ONE_AT_A_TIME]:
        js = tj.to_jax(d.state)
        assert int(_turn(js)) == d.arm
        np.testing.assert_array_equal(np.asarray(_mask(jt, js, d.arm)), d.allowed, err_msg=str(d.state))
        after, ticks, done = _step(jt, js, d.action)
        assert tj.from_jax(after) == d.after, d
        assert int(ticks) == d.ticks, d
        assert bool(done) == Team.done(d.after), d


class Batch(NamedTuple):
    """Every action from every state met, in one vmapped call each of turn, mask and step
    (one batch shape, so one compile per grid)."""

    states: list[GameState]
    actions: np.ndarray
    turns: np.ndarray
    masks: np.ndarray
    after: list[GameState]
    ticks: np.ndarray
    done: np.ndarray
    done_after: np.ndarray
    """batched_done of the states after."""


@pytest.fixture(scope="module")
def batch(plays):
    n = plays.team.n_actions
    states = [d.state for d in plays.decisions for _ in range(n)]
    actions = np.tile(np.arange(n), len(plays.decisions))
    jstates = tj.stack(states)
    turns = tj.batched_turn(jstates)
    after, ticks, done = tj.batched_step(plays.jt, jstates, actions)
    return Batch(states, actions, np.asarray(turns), np.asarray(tj.batched_mask(plays.jt, jstates, turns)),
                 tj.unstack(after), np.asarray(ticks), np.asarray(done), np.asarray(tj.batched_done(after)))


def test_the_vmapped_batch_equals_team_on_different_states(plays, batch):
    decisions, n = plays.decisions, plays.team.n_actions
    assert len(set(batch.states)) > min(1000, len(decisions) // 2)  # many different states, not one repeated
    rows = np.arange(len(decisions)) * n
    np.testing.assert_array_equal(batch.turns[rows], [d.arm for d in decisions])
    np.testing.assert_array_equal(batch.masks[rows], np.stack([d.allowed for d in decisions]))
    taken = rows + np.array([d.action for d in decisions])
    assert [batch.after[i] for i in taken] == [d.after for d in decisions]
    np.testing.assert_array_equal(batch.ticks[taken], [d.ticks for d in decisions])
    np.testing.assert_array_equal(batch.done[taken], [Team.done(d.after) for d in decisions])


def test_a_state_without_a_free_arm_is_left_as_it_is(plays):
    team = plays.team
    busy = next(d.after for d in plays.decisions if any(a.left > 0 for a in d.after.arms))
    stuck = GameState(busy.table, tuple(a._replace(left=a.left or 7, waiting=False) for a in busy.arms))
    with pytest.raises(LvibraError, match="no arm is free"):
        team.step(stuck, 0)
    after, ticks, _ = _step(plays.jt, tj.to_jax(stuck), 0)
    assert tj.from_jax(after) == stuck
    assert int(ticks) == 0
    assert int(_turn(after)) == -1


def test_random_starts_are_uniform_over_the_tables_with_a_piece():
    """The loop-free draw against the enumeration of every piece table: Team's start over
    each table, the same support, and each cell's content frequencies within 5 standard
    errors of the exact ones; drawn for one batch shape and, vmapped, one key per game."""
    team = team_for(2, 2)
    jt = tj.JaxTeam.of(team)
    tables = np.array([t.cells for t in piece_tables(2, 2)], dtype=int)
    starts = tj.unstack(tj.batched_random_start(jt, jax.random.split(jax.random.key(1), 4000)))
    assert all(s == team.start(team.table_of(s)) for s in starts)
    batch = jax.jit(tj.random_table, static_argnums=(1, 2))(jax.random.key(0), 4, (8000,))
    for drawn in (np.asarray(batch), np.array([s.table for s in starts])):
        assert {tuple(t) for t in drawn.tolist()} == {tuple(t) for t in tables.tolist()}
        for content in range(4):
            expected, got = (tables == content).mean(axis=0), (drawn == content).mean(axis=0)
            np.testing.assert_array_less(np.abs(got - expected), 5 * np.sqrt(expected * (1 - expected) / len(drawn)))


def test_the_batched_step_equals_teams_unchecked_step_for_every_action(plays, batch):
    """Every action, allowed or not, from every state met: Team.step(checked=False). A wait
    that is not allowed is where settle swaps the waits (an allowed one never needs it)."""
    team = plays.team
    swaps = raised = 0
    for i, (state, action) in enumerate(zip(batch.states, batch.actions.tolist(), strict=True)):
        try:
            expected, expected_dt = team.step(state, action, checked=False)
        except LvibraError as exc:  # no arm may decide and none is busy: the state stays
            assert "no arm is busy" in str(exc)
            assert batch.after[i] == state and batch.ticks[i] == 0, (state, action)
            raised += 1
            continue
        assert (batch.after[i], int(batch.ticks[i])) == (expected, expected_dt), (state, action)
        k = team.turn(state)
        swaps += action == team.wait_action and any(a.waiting for j, a in enumerate(expected.arms) if j != k)
    np.testing.assert_array_equal(batch.done, [Team.done(s) for s in batch.after])
    np.testing.assert_array_equal(batch.done_after, batch.done)
    assert swaps > 0 and raised > 0
