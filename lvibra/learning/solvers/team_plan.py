"""Two-arm plans: who does what when, by the exact solver, a rule or a policy.

* ``exact`` -- A* over the game's states (:mod:`lvibra.task.game`) with an admissible bound
  on the time still needed; the first finished state it takes out of the queue is a proven
  minimum makespan within the game's rules.
* ``greedy`` -- a free arm takes the piece nearest to it (shortest moveTo) that no arm holds and
  it may move to now; cleans it if it is PT, then assembles it; waits when there is none.
* ``fixed`` -- VIBRA's fixed authority per arm: while any free cell holds trash (T or PT), go to
  the nearest and clean it; then the nearest piece.
* ``one-arm`` -- the faster arm alone, with the single-arm optimum, the other waiting at home.

Both rules share :func:`_choose`, which keeps them from waiting for ever in a shared workspace:
an arm the game keeps over a cell works that cell, "nearest" means nearest among the cells it
could work on arrival (no other arm in the way) before the others, a move to a cell it
could not work comes after waiting, and no choice is taken that leads, through moves that are
the only ones allowed, to a lock or back round to a state already passed, while another is
allowed. A rule may still lock or go round where its one-step view cannot see it coming
(``bench/arms.py`` counts the plans that do not finish).
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.solvers.team_bound import bound_for
from lvibra.task.game import ArmState, GameState, Team
from lvibra.task.play import Chooser, Plan, record, run

# --- rules --------------------------------------------------------------------------------

def _choose(team: Team, state: GameState, k: int, mask: np.ndarray, cells: list[int]) -> int:
    """The rules' common choice: work the cell the arm is over if it is one of ``cells`` (or if
    the arm may not leave it), else move to the nearest of ``cells`` it could work on arrival
    (no other arm in the way), else the nearest. When that is not allowed: wait, if another arm
    is busy and this one is in no busy arm's way, or if every other arm is free and the next to
    decide can make room; else the next choice after which another arm may work its own cell,
    else the next choice, a move to a cell the arm could not work on arrival after waiting. Never a choice
    that leads to a lock (:func:`_locks`) while another is allowed."""
    layout, arm = team.layout, state.arms[k]
    here = layout.cell_at(arm.location)
    ranked = []
    # The game keeps an arm over a cell that holds something until it works it or backs off;
    # waiting there for the rule's next cell would wait forever: it works the cell instead.
    held = here >= 0 and state.table[here] != Content.EMPTY and not mask[: layout.n_cells].any()
    if here in cells or held:
        dirty = state.table[here] in (Content.PIECE_TRASH, Content.TRASH)
        ranked.append(layout.clean_action if dirty else layout.assemble_action)
    times = team.models[k].move_s[arm.location]
    # Nearest first, but a cell the other arms keep this one from working (standing where their
    # current activities end) after every cell it could work on arrival.
    targets = sorted((c for c in cells if c != here), key=lambda c: (not _workable(team, state, k, c), times[c], c))
    ranked += [layout.move_action(c) for c in targets]
    if ranked and mask[ranked[0]] and not _locks(team, state, ranked[0]):
        return ranked[0]
    busy = any(a.left > 0 for j, a in enumerate(state.arms) if j != k)
    wait = team.wait_action
    if mask[wait] and busy and not _blocks(team, state, k) and not _locks(team, state, wait):
        return wait  # another arm is busy and this one is in no busy arm's way
    if mask[wait] and not busy and _can_free(team, state, k) and not _locks(team, state, wait):
        return wait  # the next arm to decide can make room
    allowed = [a for a in ranked if mask[a]] + [int(a) for a in np.flatnonzero(mask) if a not in ranked]
    if mask[team.home_action]:  # out of the way before anywhere else the rule did not ask for
        allowed.remove(team.home_action)
        allowed.insert(len([a for a in ranked if mask[a]]), team.home_action)
    # Another arm waits on this one: prefer what lets it work its own cell afterwards; going
    # where the other arms keep this one from working is pointless while it may wait instead.
    n = layout.n_cells
    return min(allowed, key=lambda a: (_locks(team, state, a), not _frees(team, state, k, a),
                                       a < n and not _workable(team, state, k, a), allowed.index(a)))


def _locks(team: Team, state: GameState, action: int, depth: int = 16) -> bool:
    """Whether ``action`` of the arm whose turn it is leads, through choices that are the only
    ones allowed (``depth`` of them at most), to a lock: a state where the task is not done
    and the arm whose turn it is may do nothing, or back to a state already passed (the arms
    then go round for ever)."""
    after, _ = team.step(state, action, checked=False)
    seen = {state}
    for _ in range(depth):
        k = team.turn(after)
        if k is None or team.done(after):
            return False
        if after in seen:
            return True
        seen.add(after)
        options = team.options(after, k)
        if len(options) != 1:
            return not options
        after, _ = team.step(after, options[0], checked=False)
    return False


def _with(state: GameState, arms: dict[int, ArmState]) -> GameState:
    """``state`` with the arms of ``arms`` (by index) replaced."""
    return GameState(state.table, tuple(arms.get(j, a) for j, a in enumerate(state.arms)))


def _works(team: Team, state: GameState, k: int) -> bool:
    """Whether arm ``k`` may clean or assemble where it stands in ``state``."""
    return bool(team.mask(state, k)[team.layout.n_cells : team.home_action].any())


def _workable(team: Team, state: GameState, k: int, cell: int) -> bool:
    """Whether arm ``k``, once over ``cell``, could work it (clean or assemble) with every
    other arm standing where its current activity ends."""
    location = team.layout.location_of(cell)
    arms = {j: team.at_rest(a) for j, a in enumerate(state.arms)}
    arms[k] = team.at_rest(state.arms[k]._replace(location=location))
    return _works(team, _with(state, arms), k)


def _blocks(team: Team, state: GameState, k: int) -> bool:
    """Whether arm ``k``, standing where it is, would keep a busy other arm from working the
    cell its activity ends over."""
    mine = state.arms[k]._replace(waiting=True)
    for j, other in enumerate(state.arms):
        if j == k or other.left == 0 or team.layout.cell_at(other.location) < 0:
            continue
        if not _works(team, _with(state, {k: mine, j: team.at_rest(other)}), j):
            return True
    return False


def _can_free(team: Team, state: GameState, k: int) -> bool:
    """Whether the arm that decides once arm ``k`` waits has an action after which ``k`` may
    work its cell."""
    after = _with(state, {k: state.arms[k]._replace(waiting=True)})
    nxt = team.turn(after)
    if nxt is None:
        return False
    mask = team.mask(after, nxt)
    return any(_frees(team, after, nxt, int(b)) for b in np.flatnonzero(mask[: team.wait_action]))


def _frees(team: Team, state: GameState, k: int, action: int) -> bool:
    """Whether, once ``action`` of arm ``k`` ends, another arm (its wait ended) may work the
    cell it is over."""
    after = team.decide(state, k, action)
    resting = team.at_rest(after.arms[k])
    return any(_works(team, _with(after, {k: resting, j: other._replace(waiting=False)}), j)
               for j, other in enumerate(after.arms) if j != k)


def greedy(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """The nearest piece no arm holds; clean it if it needs it, then assemble it."""
    claimed = team.held_by_others(state, k)
    pieces = [c for c, v in enumerate(state.table) if v in (Content.PIECE, Content.PIECE_TRASH) and c not in claimed]
    return _choose(team, state, k, mask, pieces)


def fixed(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """VIBRA's fixed authority for each arm: clean every trash first, then assemble."""
    claimed = team.held_by_others(state, k)
    free = [c for c in range(team.layout.n_cells) if c not in claimed]
    dirty = [c for c in free if state.table[c] in (Content.TRASH, Content.PIECE_TRASH)]
    pieces = [c for c in free if state.table[c] == Content.PIECE]
    return _choose(team, state, k, mask, dirty or pieces)


def one_arm(team: Team, table: TableState) -> Plan:
    """The faster arm alone with its single-arm optimum (the closed form, at any grid size);
    the other waits at home throughout."""
    from lvibra.learning.solvers.closed_form import closed_form_plan

    plans = [closed_form_plan(model, table) for model in team.models]
    best = min(range(team.n_arms), key=lambda k: (plans[k].total_s, k))
    actions = iter(plans[best].actions)

    def choose(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        return next(actions, team.wait_action) if k == best else team.wait_action

    return run(team, table, choose, "one-arm")


# --- exact --------------------------------------------------------------------------------

DIVE_EVERY = 256
"""Expansions between two completions of a search's incumbent rule from the state just taken out
of the queue (a completion costs about as much as a few dozen expansions)."""
CHECK_EVERY = 64
"""Expansions between two looks at a search's clock."""

Decisions = list[tuple[int, int, int]]
"""(tick, arm, action) of each decision of a play, as :func:`~lvibra.task.play.record` takes them."""
NO_PLAN = "no order of actions finishes the task within the arms' conflicts"
"""Why a search of the arms gives no plan when none exists."""


class Searched(NamedTuple):
    """What the A* of the arms (:func:`search`) ended with."""

    best: tuple[int, Decisions] | None
    """The best finished play found: its makespan [ticks] and decisions (None: none)."""
    lower: int | None
    """The proven lower bound on the minimum makespan [ticks]: the least ``g + h`` left, or the
    best play's makespan when nothing left is below it (None: nothing finishes)."""
    stopped: bool
    """Its budget (states reached, or the deadline) ended it before a proof."""


def play_from(team: Team, chooser: Chooser, state: GameState, g: int, limit: int) -> tuple[int, Decisions] | None:
    """``chooser``'s play from ``state`` (reached at tick ``g``) to the end: its makespan
    [ticks] and decisions, or None when it does not finish within ``limit`` decisions."""
    decisions: Decisions = []
    while not team.done(state):
        k = team.turn(state)
        if k is None or len(decisions) >= limit:
            return None
        mask = team.mask(state, k)
        action = chooser(team, state, k, mask)
        if not mask[action]:
            return None
        decisions.append((g, k, action))
        state, dt = team.step(state, action, checked=False)
        g += dt
    return g, decisions


def search(team: Team, start: GameState, max_states: int, dive: Chooser | None = None,
           deadline: float | None = None, clock: Callable[[], float] = time.monotonic,
           incumbent: tuple[int, Decisions] | None = None) -> Searched:
    """A* from ``start`` (not finished) with the admissible
    :class:`~lvibra.learning.solvers.team_bound.TeamBound`; a state is expanded again if it is
    reached earlier later. The first finished state it takes out of the queue is a proven
    minimum. It stops once it has reached more than ``max_states`` states, or past ``deadline``
    on ``clock`` [s].

    With ``dive``, it holds an incumbent: ``dive``'s play from the start, then its completion
    from the state just taken out of the queue every :data:`DIVE_EVERY` expansions, kept when
    it finishes sooner; states whose ``g + h`` reaches the incumbent are never queued, and the
    incumbent is proven minimal once nothing queued is below it. An ``incumbent`` given (a
    finished play from ``start``: its makespan [ticks] and decisions) is the first one."""
    bound, limit = bound_for(team), team.decision_limit()
    best = incumbent
    # Each state reached: the earliest tick it is reached at, and how (parent, tick, arm, action).
    reached: dict[GameState, tuple[int, GameState | None, int, int, int]] = {start: (0, None, 0, 0, 0)}
    counter = itertools.count()
    queue = [(bound(start), 0, next(counter), start)]  # ties: the deeper state first (-g)
    push, pop, step, done, turn, options = heapq.heappush, heapq.heappop, team.step, team.done, team.turn, team.options

    def path(state: GameState) -> Decisions:
        decisions: Decisions = []
        _, before, tick, arm, choice = reached[state]
        while before is not None:
            decisions.append((tick, arm, choice))
            _, before, tick, arm, choice = reached[before]
        return decisions[::-1]

    expanded = 0
    while queue:
        f, g, _, state = pop(queue)
        g = -g
        if g > reached[state][0]:
            continue  # reached earlier since it was queued
        if best is not None and f >= best[0]:
            return Searched(best, best[0], False)  # every state left is at least as late: the minimum
        if done(state):
            return Searched((g, path(state)), g, False)  # the least g + h of all: a proven minimum
        if dive is not None and expanded % DIVE_EVERY == 0:
            dived = play_from(team, dive, state, g, limit)
            if dived is not None and (best is None or dived[0] < best[0]):
                best = dived[0], path(state) + dived[1]
        expanded += 1
        if len(reached) > max_states or (deadline is not None and expanded % CHECK_EVERY == 0 and clock() > deadline):
            push(queue, (f, -g, next(counter), state))  # back in: its bound still counts
            return Searched(best, queue[0][0] if best is None else min(queue[0][0], best[0]), True)
        k = turn(state)
        assert k is not None  # step() stops where an arm may decide, or at the end
        for action in options(state, k):
            nxt, dt = step(state, action, checked=False)
            g2 = g + dt
            h2 = g2 + bound(nxt)
            if best is not None and h2 >= best[0]:
                continue  # nothing through it beats the incumbent
            known = reached.get(nxt)
            if known is None or g2 < known[0]:
                reached[nxt] = (g2, state, g, k, action)
                push(queue, (h2, -g2, next(counter), nxt))
    return Searched(best, None if best is None else best[0], False)


def exact(team: Team, table: TableState, max_states: int = 5_000_000) -> Plan:
    """The minimum-makespan plan, proven optimal within the game's rules (:func:`search`)."""
    start = team.start(table)
    if team.done(start):
        return Plan(table, (), True, 0.0, "exact")
    found = search(team, start, max_states)
    if found.stopped:
        raise LvibraError(f"the exact search of the arms passed {max_states:,} states; use a smaller table")
    if found.best is None:
        return record(team, table, [], False, 0, "exact", NO_PLAN)
    return record(team, table, found.best[1], True, found.best[0], "exact")


RULES: dict[str, Chooser] = {"greedy": greedy, "fixed": fixed}
"""The rule-based solvers of several arms."""


def plan_team(team: Team, table: TableState, solver: str) -> Plan:
    """Plan ``table`` with ``solver``: exact, greedy, fixed or one-arm."""
    if solver == "exact":
        return exact(team, table)
    if solver == "one-arm":
        return one_arm(team, table)
    if solver in RULES:
        return run(team, table, RULES[solver], solver)
    raise LvibraError(f"unknown solver of several arms {solver!r}; use exact, greedy, fixed or one-arm")
