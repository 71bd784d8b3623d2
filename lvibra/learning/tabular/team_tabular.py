"""The tabular learners of the arms' Markov game: SMDP Q-learning in the game of any number of
arms (:mod:`lvibra.task.game`), each arm a player with one shared reward, minus the seconds
that pass.

* **independent** -- each arm's control agent has its own Q-table over its **own observation**
  (:func:`own_view`): the table (the shared camera), where it stands, and the other arms'
  current activities (what the society's ``inform`` messages tell it), not the time those
  activities still run (that needs the other arms' motion models). Its update spans the time
  from one of *its* decisions to its next one; whatever the other arms decided meanwhile is
  part of its environment, which keeps changing while they learn too.
* **central** -- one Q-table over the **joint state** (:func:`joint_view`: the whole
  :class:`~lvibra.task.game.GameState`, remaining ticks included) choosing the acting
  arm's action; its update spans the time from one decision of either arm to the next.

Both use the semi-Markov Q-learning rule with gamma = 1: after a decision, the target is minus
the seconds until the same agent decides again plus the best Q-value of its next decision (over
the actions the game allows then); when the task is done the value to go is 0, so an agent's
return is minus the makespan. A truncated episode (the decision limit, or a lock of the arms'
conflicts) leaves its last decisions without a target. Q starts at 0, above every true value
(all are negative), so the greedy choice keeps trying what it has not yet tried; exploration
is epsilon-greedy within the mask, epsilon falling linearly to 0 over the run. The game is
deterministic, so the learning rate defaults to 1 (the exact update).

On panda2 2x2 the own observation happens to tell apart every one of the 9,288 decision states
reachable from a table with a piece: there, what separates the two learners is not what they
see but what they learn against. The central one's target assumes the next decider acts on
the same values (Bellman's optimality over the joint game); an independent one's target is
whatever its teammate did meanwhile, explorations included, and that teammate keeps changing
(a non-stationary environment), so the pair can settle where neither arm alone can do better
but both together could.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.modes import choose
from lvibra.learning.team_learner import PROGRESS_EVERY, LearnerKind, TeamConfig, check_grid, piece_tables
from lvibra.task.game import ArmState, GameState, Team

# --- observations ------------------------------------------------------------------------

def own_view(state: GameState, k: int) -> tuple[int, ...]:
    """Arm ``k``'s own observation: every cell's content digit, the location it stands at, and
    each other arm's activity (:class:`~lvibra.motion.conflicts.Activities` encoding), in the
    arms' order."""
    arms = state.arms
    return (*state.table, arms[k].location, *(a.activity for j, a in enumerate(arms) if j != k))


def joint_view(state: GameState, k: int) -> tuple[int, ...]:
    """The whole game state as integers: the cells, then each arm's :class:`ArmState` fields."""
    return (*state.table, *(int(v) for arm in state.arms for v in arm))


VIEWS: dict[LearnerKind, Callable[[GameState, int], tuple[int, ...]]] = {
    LearnerKind.INDEPENDENT: own_view, LearnerKind.CENTRAL: joint_view}
"""Each tabular learner's observation."""


def view_fields(kind: LearnerKind, n_cells: int, arms: tuple[str, ...]) -> tuple[str, ...]:
    """The names of the integers of ``kind``'s observation on a grid of ``n_cells`` cells
    worked by ``arms``."""
    cells = tuple(f"c{c}" for c in range(n_cells))
    if kind is LearnerKind.INDEPENDENT:  # each other arm's activity, in the arms' order
        return (*cells, "location", *("other.activity" for _ in arms[1:]))
    return (*cells, *(f"{name}.{f}" for name in arms for f in ArmState._fields))


def n_tables(kind: LearnerKind, n_arms: int) -> int:
    """How many Q-tables ``kind`` learns: one per arm, or one."""
    return n_arms if kind is LearnerKind.INDEPENDENT else 1


# --- the tabular learner -------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class TabularLearner:
    """Q-tables of one kind: one per arm (independent) or one for all (central), each a dict
    from an observation (``width`` integers) to its (A,) Q-values [s]; a row is added when
    first seen."""

    kind: LearnerKind
    n_actions: int
    width: int
    tables: tuple[dict[tuple[int, ...], np.ndarray], ...] = field(repr=False)

    @classmethod
    def empty(cls, kind: LearnerKind, team: Team) -> TabularLearner:
        """A learner of ``team``'s game that has seen nothing yet."""
        width = len(view_fields(kind, team.layout.n_cells, team.names))
        return cls(kind, team.n_actions, width, tuple({} for _ in range(n_tables(kind, team.n_arms))))

    @property
    def n_values(self) -> int:
        """Q-table entries, over all tables."""
        return sum(len(t) for t in self.tables) * self.n_actions

    def agent(self, k: int) -> int:
        """The table arm ``k`` decides with."""
        return k if self.kind is LearnerKind.INDEPENDENT else 0

    def row(self, state: GameState, k: int) -> np.ndarray:
        """The Q-values of arm ``k``'s observation of ``state``, added as zeros when new."""
        table, key = self.tables[self.agent(k)], VIEWS[self.kind](state, k)
        row = table.get(key)
        if row is None:
            row = table[key] = np.zeros(self.n_actions)
        return row

    def act(self, team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        """The allowed action of highest Q (the first of equals); an observation never seen
        gets the first allowed action."""
        legal = np.flatnonzero(mask)
        if not legal.size:
            raise LvibraError(f"{team.names[k]} may do nothing now: there is no action to choose")
        row = self.tables[self.agent(k)].get(VIEWS[self.kind](state, k))
        return int(legal[0] if row is None else legal[np.argmax(row[legal])])

    __call__ = act

    def arrays(self) -> dict[str, np.ndarray]:
        """``states{j}`` (S, width) int64 observations and ``q{j}`` (S, A) float64 Q-values [s]
        of table j, in the order first seen."""
        out: dict[str, np.ndarray] = {}
        for j, table in enumerate(self.tables):
            out[f"states{j}"] = np.array(list(table), dtype=np.int64).reshape(len(table), self.width)
            out[f"q{j}"] = np.array(list(table.values()), dtype=np.float64).reshape(len(table), self.n_actions)
        return out

    @classmethod
    def from_arrays(cls, kind: LearnerKind, n_actions: int, width: int, arrays: dict[str, np.ndarray],
                    n_arms: int) -> TabularLearner:
        """Inverse of :meth:`arrays` (for arrays the policy file's reader has checked)."""
        tables = tuple(dict(zip(map(tuple, arrays[f"states{j}"].tolist()), arrays[f"q{j}"].astype(np.float64)))
                       for j in range(n_tables(kind, n_arms)))
        return cls(kind, n_actions, width, tables)


# --- training ------------------------------------------------------------------------------

def train_tabular(team: Team, kind: LearnerKind | str, config: TeamConfig = TeamConfig(),
               progress: Callable[[int], None] | None = None) -> TabularLearner:
    """Learn ``kind``'s Q-tables on ``team`` by SMDP Q-learning (see the module docstring);
    ``progress(episodes done)`` is called every :data:`PROGRESS_EVERY` episodes and at the end.
    The same team, kind and config give the same tables, bit for bit."""
    kind = choose(LearnerKind, kind, "learner")
    layout = team.layout
    check_grid(layout.rows, layout.cols)
    tables = [TableState.parse(t, layout.rows, layout.cols) for t in config.tables] or piece_tables(layout.rows, layout.cols)
    starts = [team.start(t) for t in tables]
    rng = np.random.default_rng(config.seed)
    learner = TabularLearner.empty(kind, team)
    limit = team.decision_limit()
    for episode in range(config.episodes):
        epsilon = config.epsilon * (1 - episode / config.episodes)
        start = starts[int(rng.integers(len(starts)))]
        _episode(team, learner, start, rng, epsilon, config.alpha, limit)
        if progress is not None and ((episode + 1) % PROGRESS_EVERY == 0 or episode + 1 == config.episodes):
            progress(episode + 1)
    return learner


def _episode(team: Team, learner: TabularLearner, state: GameState, rng: np.random.Generator, epsilon: float,
             alpha: float, limit: int) -> None:
    """One epsilon-greedy episode from ``state``, updating each agent's Q when it decides
    again (and every agent's when the task is done)."""
    pending: dict[int, tuple[np.ndarray, int, int]] = {}  # agent -> (its Q row, action, tick decided)
    now = decisions = 0
    while not team.done(state):
        k = team.turn(state)
        assert k is not None  # step() stops where an arm may decide, or at the end
        mask = team.mask(state, k)
        if decisions >= limit or not mask.any():
            return  # truncated: no target for the decisions still pending
        agent, row = learner.agent(k), learner.row(state, k)
        legal = np.flatnonzero(mask)
        if agent in pending:
            _update(pending.pop(agent), now, team.period, float(row[legal].max()), alpha)
        values = row[legal]
        if rng.random() < epsilon:
            action = int(legal[rng.integers(len(legal))])
        else:
            best = legal[values == values.max()]
            action = int(best[rng.integers(len(best))]) if len(best) > 1 else int(best[0])
        pending[agent] = (row, action, now)
        state, ticks = team.step(state, action, checked=False)
        now, decisions = now + ticks, decisions + 1
    for entry in pending.values():
        _update(entry, now, team.period, 0.0, alpha)


def _update(entry: tuple[np.ndarray, int, int], now: int, period: float, value: float, alpha: float) -> None:
    """Q(s, a) += alpha (target - Q(s, a)) for the decision ``entry`` (its Q row, action and
    tick), the agent deciding again at tick ``now`` with ``value`` [s] to go (0 at the end):
    the target is minus the seconds between the two decisions, plus that value."""
    row, action, tick = entry
    row[action] += alpha * (value - (now - tick) * period - row[action])
