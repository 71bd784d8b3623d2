"""The exact search of the arms within a budget: A* that always holds a plan and a proven bound.

:func:`~lvibra.learning.solvers.team_plan.exact` proves the minimum makespan, but on a 4x4 table
of two arms its queue outgrows any machine. :func:`anytime` runs the same A*
(:func:`~lvibra.learning.solvers.team_plan.search`: the same game, the same admissible
:class:`~lvibra.learning.solvers.team_bound.TeamBound`) under a time and a state budget and
keeps, all along:

* an **incumbent**, the best finished plan found so far: first the play of a rule or a learned
  policy (greedy unless told) from the start, then its completion ("dive") from the state A*
  takes out of its queue every :data:`~lvibra.learning.solvers.team_plan.DIVE_EVERY` expansions, kept when it finishes sooner; a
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
import math
import time
from collections.abc import Callable

from lvibra.cell.table import TableState
from lvibra.errors import ParameterError
from lvibra.learning.solvers.team_plan import NO_PLAN, Decisions, greedy, search
from lvibra.task.game import Team
from lvibra.task.play import Chooser, Plan, record

MAX_TIME_LIMIT_S = 7 * 24 * 3600.0
"""The longest budget a search may be given [s]: a week."""


def check_time_limit(time_limit_s: float) -> None:
    """ParameterError unless ``time_limit_s`` [s] is a search's budget: > 0, at most a week."""
    if not 0 < time_limit_s <= MAX_TIME_LIMIT_S or math.isnan(time_limit_s):
        raise ParameterError("time_limit_s", f"= {time_limit_s:g} is invalid: the search's time limit is a number of "
                             f"seconds > 0, at most {MAX_TIME_LIMIT_S:.0f} (a week)")


def anytime(team: Team, table: TableState, time_limit_s: float, max_states: int = 5_000_000,
            clock: Callable[[], float] = time.monotonic, chooser: Chooser = greedy, solver: str = "exact",
            incumbent: tuple[int, Decisions] | None = None) -> Plan:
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
        incumbent: a finished play from the start, its makespan [ticks] and decisions (tick, arm,
            action), to start from (a rollout search's best, for instance).
    """
    check_time_limit(time_limit_s)
    deadline = clock() + time_limit_s
    start = team.start(table)
    if team.done(start):
        return searched_plan(team, table, (0, []), 0, solver)  # nothing to do: proven at once
    found = search(team, start, max_states, chooser, deadline, clock, incumbent)
    reason = (f"no finished plan found within {time_limit_s:g} s and {max_states:,} states of search" if found.stopped
              else NO_PLAN)
    return searched_plan(team, table, found.best, found.lower, solver, reason)


def searched_plan(team: Team, table: TableState, best: tuple[int, Decisions] | None, lower: int | None, solver: str,
                  reason: str = "") -> Plan:
    """The plan a search within a budget ends with: its ``best`` play (makespan [ticks] and
    decisions; None: none found, for ``reason``) replayed through the game, with
    ``lower_bound_s`` from the bound it proved, ``lower`` [ticks] (None: none), and ``optimal``
    when that bound meets the plan's makespan."""
    bound = None if lower is None else team.seconds(lower)
    if best is None:
        return dataclasses.replace(record(team, table, [], False, 0, solver, reason), lower_bound_s=bound, optimal=False)
    ticks, decisions = best
    return dataclasses.replace(record(team, table, decisions, True, ticks, solver), lower_bound_s=bound,
                               optimal=lower is not None and lower >= ticks)
