"""The exact search of the arms within a budget: A* that always holds a plan and a proven bound.

:func:`~lvibra.learning.solvers.team_plan.exact` proves the minimum makespan, but on a 4x4 table
of two arms its queue outgrows any machine. :func:`anytime` runs the same A* (the same game,
the same admissible :class:`~lvibra.learning.solvers.team_bound.TeamBound`) under a time and
a state budget and keeps, all along:

* an **incumbent**, the best finished plan found so far: first the play of a rule or a learned
  policy (greedy unless told) from the start, then its completion ("dive") from the state A*
  takes out of its queue every :data:`DIVE_EVERY` expansions, kept when it finishes sooner; a
  policy's plan is so the search's first incumbent, and the search only improves on it;
* a **lower bound**: the least ``g + h`` in the queue. Every plan passes through a state in the
  queue whose ``g + h`` is at most its makespan (``h`` is admissible), so no plan finishes
  before it.

States whose ``g + h`` reaches the incumbent's makespan are never queued: nothing through them
beats it. The search ends with a proof (``optimal``) when it takes a finished state out of the
queue, or when the queue runs dry under the incumbent; otherwise, when its budget ends, with
the incumbent and the bound. Within the rules of the game the gap ``total / bound - 1`` is then
the most the incumbent can be above the minimum.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
import time
from collections.abc import Callable

from lvibra.cell.table import TableState
from lvibra.errors import ParameterError
from lvibra.learning.solvers.team_bound import bound_for
from lvibra.learning.solvers.team_plan import greedy
from lvibra.task.game import GameState, Team
from lvibra.task.play import Chooser, Plan, record

DIVE_EVERY = 256
"""Expansions between two greedy completions from the state just taken out of the queue (a
completion costs about as much as a few dozen expansions)."""
CHECK_EVERY = 64
"""Expansions between two looks at the clock."""
MAX_TIME_LIMIT_S = 7 * 24 * 3600.0
"""The longest budget a search may be given [s]: a week."""

Decisions = list[tuple[int, int, int]]
"""(tick, arm, action) of each decision of a play, as :func:`~lvibra.task.play.record` takes them."""


def check_time_limit(time_limit_s: float) -> None:
    """ParameterError unless ``time_limit_s`` [s] is a search's budget: > 0, at most a week."""
    if not 0 < time_limit_s <= MAX_TIME_LIMIT_S or math.isnan(time_limit_s):
        raise ParameterError("time_limit_s", f"= {time_limit_s:g} is invalid: the search's time limit is a number of "
                             f"seconds > 0, at most {MAX_TIME_LIMIT_S:.0f} (a week)")


def _dive(team: Team, chooser: Chooser, state: GameState, g: int, limit: int) -> tuple[int, Decisions] | None:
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


def anytime(team: Team, table: TableState, time_limit_s: float, max_states: int = 5_000_000,
            clock: Callable[[], float] = time.monotonic, chooser: Chooser = greedy, solver: str = "exact") -> Plan:
    """The best plan A* finds within ``time_limit_s`` [s] of search and ``max_states`` states
    reached, with ``lower_bound_s`` (no plan of the game finishes sooner) and ``optimal`` (the
    bound meets the plan's makespan) set.

    Args:
        team: the game of the arms.
        table: the start table.
        time_limit_s: the search's budget of wall time [s], in (0, a week].
        max_states: the most states the search may reach (the memory it may take).
        clock: the clock the budget is read on [s].
        chooser: the rule or learned policy whose plays are the incumbents (greedy's unless told).
        solver: the plan's solver name (``"exact"``, or ``"policy"`` for a learned chooser's search).
    """
    check_time_limit(time_limit_s)
    deadline = clock() + time_limit_s
    start = team.start(table)
    if team.done(start):
        return dataclasses.replace(Plan(table, (), True, 0.0, solver), lower_bound_s=0.0, optimal=True)
    bound, limit = bound_for(team), team.decision_limit()
    best: tuple[int, Decisions] | None = None
    reached: dict[GameState, tuple[int, GameState | None, int, int, int]] = {start: (0, None, 0, 0, 0)}
    counter = itertools.count()
    queue = [(bound(start), 0, next(counter), start)]
    push, pop, step, options = heapq.heappush, heapq.heappop, team.step, team.options

    def path(state: GameState) -> Decisions:
        decisions: Decisions = []
        _, before, tick, arm, choice = reached[state]
        while before is not None:
            decisions.append((tick, arm, choice))
            _, before, tick, arm, choice = reached[before]
        return decisions[::-1]

    def finish(ticks: int, decisions: Decisions, lower: int) -> Plan:
        plan = record(team, table, decisions, True, ticks, solver)
        return dataclasses.replace(plan, lower_bound_s=team.seconds(lower), optimal=lower >= ticks)

    expanded = 0
    while queue:
        f, g, _, state = pop(queue)
        g = -g
        if g > reached[state][0]:
            continue  # reached earlier since it was queued
        if best is not None and f >= best[0]:
            break  # every state left is at least as late as the incumbent: it is the minimum
        if team.done(state):
            return finish(g, path(state), g)  # the least g + h of all: a proven minimum
        if expanded % DIVE_EVERY == 0:
            dive = _dive(team, chooser, state, g, limit)
            if dive is not None and (best is None or dive[0] < best[0]):
                best = dive[0], path(state) + dive[1]
        expanded += 1
        if (expanded % CHECK_EVERY == 0 and clock() > deadline) or len(reached) > max_states:
            push(queue, (f, -g, next(counter), state))  # back in: its bound still counts
            break
        k = team.turn(state)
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
    if best is None:
        reason = ("no order of actions finishes the task within the arms' conflicts" if not queue else
                  f"no finished plan found within {time_limit_s:g} s and {max_states:,} states of search")
        return dataclasses.replace(record(team, table, [], False, 0, solver, reason),
                                   lower_bound_s=team.seconds(queue[0][0]) if queue else None, optimal=False)
    lower = min(queue[0][0], best[0]) if queue else best[0]
    return finish(best[0], best[1], lower)
