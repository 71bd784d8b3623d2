"""Beam search of the arms' game with the learned value as its guide and the admissible bound
as its proof: a plan-time search on top of a neural policy of several arms, within a time
limit. ``bench/team_neural.py`` measures it against the A* search within a time limit from the
same start (``plan --solver policy --time-limit S``, :mod:`~lvibra.learning.solvers.team_anytime`):
on panda2_dense 4x4 their plans came out alike and A*'s bounds far tighter, so the command runs
A*, and this search is the library's (:func:`beam_search`).

One pass of width W goes down the game a decision at a time. From every state of its layer it
takes every allowed action (:meth:`~lvibra.task.game.Team.options`, then
:meth:`~lvibra.task.game.Team.step`); of the children it keeps the W whose ``g + V`` is least,
``g`` the ticks so far and ``V`` the learned time to go (minus the best allowed Q of the arm on
turn, one batched, jitted network call per layer). A finished child is a plan: the best one is
the incumbent. A child whose ``g + h`` (``h``:
:class:`~lvibra.learning.solvers.team_bound.TeamBound`, admissible) reaches the incumbent
cannot beat it and is dropped; so is a state reached again in the same layer later than it was
first.

**Its bound.** Take any plan of the game. Layer by layer, its state is kept, or it was dropped
by the width (so ``g + h`` of it, at most that plan's makespan, is at least the least ``g + h``
the pass dropped), or by the incumbent (so the incumbent is no later), or it is finished (so
the incumbent is no later). A pass therefore proves ``min(incumbent, least g + h it dropped or
left when its time ended)`` a lower bound on the minimum makespan; the bound of the search is
the largest of its passes' and of ``h`` at the start. The plan is proven minimal when the bound
meets the incumbent (a pass that dropped nothing by width is an exhaustive search).

Passes run with widths :data:`FIRST_WIDTH`, twice that, and so on, each starting from the best
incumbent so far (the policy's own play, or a given one such as the best rollout of
:mod:`~lvibra.learning.neural.team_search`), until a proof or the time limit.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lvibra.cell.table import TableState
from lvibra.learning.solvers.team_anytime import check_time_limit, searched_plan
from lvibra.learning.solvers.team_bound import bound_for
from lvibra.learning.solvers.team_plan import NO_PLAN, Decisions, play_from
from lvibra.task.game import GameState, Team
from lvibra.task.play import Plan

if TYPE_CHECKING:
    from lvibra.learning.neural.team_neural import NeuralTeamLearner

FIRST_WIDTH = 16
"""The first pass's width (states kept per layer); each next pass doubles it."""
MAX_WIDTH = 1 << 16
"""The widest pass (the layer's children, some 20 per state, are held at once)."""
BATCHES = (256, 2048)
"""States per call of the jitted value: a layer is padded to the first that holds it, or to a
multiple of the last (two compilations; a narrow pass's layer is not padded eightfold)."""

Path = tuple[Any, tuple[int, int, int]] | None
"""How a state was reached: (the parent's path, (tick, arm, action)), None at the start."""


@functools.lru_cache(maxsize=8)
def _values(hidden: int) -> Any:
    """The jitted ``(params, JaxTeam, TeamArrays, batch) -> (B,)`` learned time to go [s] of
    each state (minus the best allowed Q of the arm on turn; 0 once the task is done)."""
    import jax
    import jax.numpy as jnp

    from lvibra.learning.neural import team_jax as tj
    from lvibra.learning.neural.neural_net import REWARD_SCALE
    from lvibra.learning.neural.team_neural_net import TeamQNet, features, q_values

    net = TeamQNet(hidden)

    def value(params: Any, jt: Any, ta: Any, s: Any) -> Any:
        k = jnp.maximum(tj.turn(s), 0)
        mask = tj.mask(jt, s, k)
        q = q_values(net, params, *features(jt, ta, s, k, mask))
        best = jnp.max(jnp.where(mask, q, -jnp.inf))
        return jnp.where(tj.done(s) | ~mask.any(), 0.0, -best * REWARD_SCALE)

    return jax.jit(jax.vmap(value, in_axes=(None, None, None, 0)))


def _decisions(path: Path) -> Decisions:
    out: Decisions = []
    while path is not None:
        path, decision = path
        out.append(decision)
    return out[::-1]


class _Beam:
    """The passes of one search: the game, the learner's values, the incumbent and the bound."""

    def __init__(self, learner: NeuralTeamLearner, team: Team, deadline: float, clock: Callable[[], float],
                 incumbent: tuple[int, Decisions] | None) -> None:
        self.team, self.deadline, self.clock = team, deadline, clock
        self.jt, self.ta, self.params = learner.on(team)
        self.value = _values(learner.config.hidden)
        self.bound = bound_for(team)
        self.best = incumbent
        self.stopped = False

    def seconds_to_go(self, states: list[GameState]) -> np.ndarray:
        """The learned time to go of each state [ticks]."""
        from lvibra.learning.neural import team_jax as tj

        out = np.empty(len(states))
        size = next((b for b in BATCHES if len(states) <= b), BATCHES[-1])
        for i in range(0, len(states), size):
            chunk = states[i:i + size]
            batch = tj.stack(chunk + [chunk[-1]] * (size - len(chunk)))
            out[i:i + len(chunk)] = np.asarray(self.value(self.params, self.jt, self.ta, batch))[: len(chunk)]
        return out / self.team.period

    def run(self, start: GameState, width: int) -> float:
        """One pass of ``width`` from ``start``: the lower bound it proves [ticks] (see the module
        docstring); the incumbent improves as it goes."""
        team, bound = self.team, self.bound
        layer: dict[GameState, tuple[int, Path]] = {start: (0, None)}
        dropped = math.inf
        for _ in range(team.decision_limit()):
            if not layer:
                break
            if self.clock() > self.deadline:
                self.stopped = True
                dropped = min(dropped, *(g + bound(s) for s, (g, _) in layer.items()))
                break
            children: dict[GameState, tuple[int, Path, int]] = {}
            for state, (g, path) in layer.items():
                k = team.turn(state)
                assert k is not None  # step() stops where an arm may decide, or at the end
                for action in team.options(state, k):
                    nxt, dt = team.step(state, action, checked=False)
                    g2, via = g + dt, (path, (g, k, action))
                    if team.done(nxt):
                        if self.best is None or g2 < self.best[0]:
                            self.best = g2, _decisions(via)
                        continue
                    h = g2 + bound(nxt)
                    if self.best is not None and h >= self.best[0]:
                        continue
                    known = children.get(nxt)
                    if known is None or g2 < known[0]:
                        children[nxt] = (g2, via, h)
            if self.best is not None:  # an incumbent found in this layer prunes its siblings
                children = {s: c for s, c in children.items() if c[2] < self.best[0]}
            if len(children) > width:
                states = list(children)
                score = np.array([children[s][0] for s in states]) + self.seconds_to_go(states)
                order = np.argsort(score, kind="stable")
                dropped = min(dropped, *(children[states[i]][2] for i in order[width:]))
                children = {states[i]: children[states[i]] for i in order[:width]}
            layer = {s: (g, via) for s, (g, via, _) in children.items()}
        return dropped if self.best is None else min(dropped, self.best[0])


def beam_search(learner: NeuralTeamLearner, team: Team, table: TableState, time_limit_s: float,
                incumbent: tuple[int, Decisions] | None = None, clock: Callable[[], float] = time.monotonic,
                solver: str = "policy") -> Plan:
    """The best plan the learner-guided beam search (module docstring) finds within
    ``time_limit_s`` [s], with ``lower_bound_s`` (no plan finishes sooner) and ``optimal`` set.

    Args:
        learner: the neural policy of several arms whose value guides the search.
        team: the game of the arms.
        table: the start table.
        time_limit_s: the budget of wall time [s], in (0, a week].
        incumbent: a finished play from the start, its makespan [ticks] and decisions (tick, arm,
            action), to start from; else the learner's own play.
        clock: the clock the budget is read on [s].
        solver: the plan's solver name.
    """
    check_time_limit(time_limit_s)
    start = team.start(table)
    if team.done(start):
        return searched_plan(team, table, (0, []), 0, solver)  # nothing to do: proven at once
    deadline = clock() + time_limit_s
    own = play_from(team, learner, start, 0, team.decision_limit())
    if incumbent is None or (own is not None and own[0] < incumbent[0]):
        incumbent = own
    search = _Beam(learner, team, deadline, clock, incumbent)
    lower, width = float(search.bound(start)), FIRST_WIDTH
    while not search.stopped and width <= MAX_WIDTH:
        lower = max(lower, search.run(start, width))
        if search.best is not None and lower >= search.best[0]:
            break
        width *= 2
    if search.best is None and math.isinf(lower):  # nothing was dropped and nothing finished: the game has no plan
        return searched_plan(team, table, None, None, solver, NO_PLAN)
    proven = int(lower if search.best is None else min(lower, search.best[0]))
    return searched_plan(team, table, search.best, proven, solver,
                         f"no finished plan found within {time_limit_s:g} s of search")
