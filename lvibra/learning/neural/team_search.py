"""Search on top of the learned policy of several arms: K rollouts of the policy at once, the
best one kept (``lvibra plan --solver policy --policy P --search K``).

The rollouts are played by the jitted game of :mod:`lvibra.learning.neural.team_jax`, all K
as one batch in one ``while_loop``, each to its end, to the decision limit, or until it is
later than the best one finished so far (it can no longer win; it stops unfinished). They are made diverse
the two ways the learned-heuristic schedulers do it (POMO, Kwon et al. 2020: one rollout per
first move; the attention model with sampling, Kool et al. 2019):

* **first moves**: rollout i starts with the i-th best allowed action of the arm on turn at the
  start (by the network's Q) and goes on greedily; the first of them is the policy's own play;
* **sampling**: once every first move has its rollout, the others draw each decision from the
  softmax of Q over the allowed actions at a temperature in seconds of makespan
  (:data:`TEMPERATURE_S`), by the Gumbel-max trick, each from its own seeded key.

POMO's other source, the instance's symmetries, does not carry over: a mirrored table is
another task here, since the arms stand where they stand and every move's duration is the
arm's own.

The best finished rollout (least makespan, the lowest index among equals) is replayed through
:class:`~lvibra.task.game.Team` (:func:`~lvibra.task.play.record`, which refuses a decision
that does not replay), so its plan is the game's own. The policy's own play, as
:func:`~lvibra.task.play.run` plays it, is a candidate too: the search is never worse than
the policy.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from lvibra.cell.table import TableState
from lvibra.errors import ParameterError
from lvibra.learning.solvers.team_plan import Decisions
from lvibra.task.game import Team
from lvibra.task.play import Plan, record, run

if TYPE_CHECKING:
    from lvibra.learning.neural.team_neural import NeuralTeamLearner

MAX_ROLLOUTS = 4096
"""The most rollouts one search plays (they are one batch: memory grows with it)."""
TEMPERATURE_S = 0.5
"""The sampled rollouts' temperature [s of makespan]: an action whose Q is this much worse than
the best is e times less likely. Measured on panda2 3x3 (``bench/team_neural.py``'s 100 tables,
a learner of 1 000 000 decisions, 256 rollouts; the search's makespan over exact's, mean /
worst): 0.1 s 1.0110 / 1.0868, 0.25 s 1.0044 / 1.0509, 0.5 s 1.0037 / 1.0405, 1 s 1.0065 /
1.0563, 2 s 1.0120 / 1.0721."""


def check_rollouts(rollouts: int) -> None:
    """ParameterError unless ``rollouts`` is a count of rollouts, 1 .. :data:`MAX_ROLLOUTS`."""
    if isinstance(rollouts, bool) or not isinstance(rollouts, int | np.integer) or not 1 <= rollouts <= MAX_ROLLOUTS:
        raise ParameterError("search", f"= {rollouts!r} is invalid: the search plays a whole number of rollouts of the "
                             f"policy, 1 .. {MAX_ROLLOUTS}")


class Rollouts(NamedTuple):
    """K plays of the game from one start (numpy arrays, a leading axis of K)."""

    ticks: np.ndarray
    """(K,) the makespan of each [ticks] (where it stopped, if unfinished)."""
    done: np.ndarray
    """(K,) bool: it finished the task (a rollout later than the best finished one is stopped
    there, unfinished: it could not have won)."""
    decisions: np.ndarray
    """(K,) the decisions it took."""
    tick: np.ndarray
    """(K, limit) the tick of each decision."""
    arm: np.ndarray
    """(K, limit) the arm that took it."""
    action: np.ndarray
    """(K, limit) the action."""

    def decided(self, i: int) -> Decisions:
        """Rollout ``i``'s decisions as (tick, arm, action), the form :func:`record` replays."""
        n = int(self.decisions[i])
        return list(zip(self.tick[i, :n].tolist(), self.arm[i, :n].tolist(), self.action[i, :n].tolist(), strict=True))

    def best(self) -> int | None:
        """The finished rollout of least makespan (the lowest index among equals); None if none
        finished."""
        if not self.done.any():
            return None
        return int(np.argmin(np.where(self.done, self.ticks, np.iinfo(np.int64).max)))


@functools.lru_cache(maxsize=8)
def _program(hidden: int) -> Any:
    """The jitted search ``(params, JaxTeam, TeamArrays, start, keys, temperature) ->
    (ticks, done, decisions, tick, arm, action)`` for a network of width ``hidden``; K (the
    keys' count) and the decision limit (``tick``'s width) are read from the shapes."""
    import jax
    import jax.numpy as jnp

    from lvibra.learning.neural import team_jax as tj
    from lvibra.learning.neural.dqn import masked_argmax
    from lvibra.learning.neural.neural_net import REWARD_SCALE
    from lvibra.learning.neural.team_neural_net import TeamQNet, features, q_values

    net = TeamQNet(hidden)

    def allowed(jt: Any, s: Any) -> tuple[Any, Any]:
        k = jnp.maximum(tj.turn(s), 0)
        return k, tj.mask(jt, s, k)

    def decide(params: Any, jt: Any, ta: Any, s: Any, k: Any, mask: Any, first: Any, scale: Any, key: Any,
               n: Any) -> tuple[Any, Any]:
        """One rollout's action: ``first`` (-1: none) as its first, then greedy (``scale`` 0)
        or sampled at ``scale`` = 1 / temperature in Q units; and its next key."""
        key, noise = jax.random.split(key)
        q = q_values(net, params, *features(jt, ta, s, k, mask))
        choice = masked_argmax(jnp.where(scale > 0, q * scale + jax.random.gumbel(noise, q.shape), q), mask)
        return jnp.where((n == 0) & (first >= 0), first, choice).astype(jnp.int32), key

    def search(params: Any, jt: Any, ta: Any, start: Any, keys: Any, temperature_s: Any, limit: int) -> tuple[Any, ...]:
        count = keys.shape[0]
        k, mask = allowed(jt, start)
        q = q_values(net, params, *features(jt, ta, start, k, mask))
        # The allowed first actions, best Q first (the lowest index among equals, as the greedy choice).
        order = jnp.argsort(-jnp.where(mask, q, -jnp.inf), stable=True)
        index = jnp.arange(count)
        n_first = jnp.sum(mask)
        first = jnp.where(index < n_first, order[jnp.minimum(index, order.shape[0] - 1)], -1)
        scale = jnp.where(index < n_first, 0.0, REWARD_SCALE / temperature_s)
        games = jax.tree.map(lambda x: jnp.broadcast_to(x, (count, *x.shape)), start)
        every = functools.partial(jax.vmap(allowed, in_axes=(None, 0)), jt)
        ended = jax.vmap(tj.done)
        never = jnp.iinfo(jnp.int32).max

        def going(carry: tuple[Any, ...]) -> Any:
            # A rollout goes on until it ends, or once it is later than the best one finished
            # (it can no longer win), or at the decision limit.
            s, _, mask, ticks, n, _, _, _, _, best = carry
            return ~ended(s) & (n < limit) & mask.any(-1) & (ticks <= best)

        def body(carry: tuple[Any, ...]) -> tuple[Any, ...]:
            s, k, mask, ticks, n, keys, at, arms, actions, best = carry
            go = going(carry)
            action, keys = jax.vmap(decide, in_axes=(None, None, None, 0, 0, 0, 0, 0, 0, 0))(
                params, jt, ta, s, k, mask, first, scale, keys, n)
            slot = (index, jnp.minimum(n, limit - 1))
            at, arms = at.at[slot].set(jnp.where(go, ticks, at[slot])), arms.at[slot].set(jnp.where(go, k, arms[slot]))
            actions = actions.at[slot].set(jnp.where(go, action, actions[slot]))
            after, dt, _ = jax.vmap(tj.step, in_axes=(None, 0, 0))(jt, s, action)
            s = jax.tree.map(lambda new, old: jnp.where(go.reshape(-1, *[1] * (old.ndim - 1)), new, old), after, s)
            ticks, n = ticks + jnp.where(go, dt, 0), n + go
            best = jnp.minimum(best, jnp.min(jnp.where(ended(s), ticks, never)))
            return (s, *every(s), ticks, n, keys, at, arms, actions, best)

        blank = jnp.zeros((count, limit), jnp.int32)
        zero = jnp.zeros(count, jnp.int32)
        carry = (games, *every(games), zero, zero, keys, blank, blank, blank, jnp.int32(never))
        s, _, _, ticks, n, _, at, arms, actions, _ = jax.lax.while_loop(lambda c: going(c).any(), body, carry)
        return ticks, ended(s), n, at, arms, actions

    return jax.jit(search, static_argnames="limit")


def rollouts(learner: NeuralTeamLearner, team: Team, table: TableState, count: int, seed: int = 0,
             temperature_s: float = TEMPERATURE_S) -> Rollouts:
    """``count`` rollouts of ``learner`` from ``table`` (every arm at home), diverse by first
    moves and then by sampling at ``temperature_s`` [s] (see the module docstring), seeded by
    ``seed``."""
    import jax

    from lvibra.learning.neural import team_jax as tj

    check_rollouts(count)
    if not temperature_s > 0 or not np.isfinite(temperature_s):
        raise ParameterError("temperature_s", f"= {temperature_s!r} is invalid: a sampling temperature is a number of "
                             "seconds > 0")
    jt, ta, params = learner.on(team)
    keys = jax.random.split(jax.random.PRNGKey(seed), count)
    start = tj.to_jax(team.start(table))
    out = _program(learner.config.hidden)(params, jt, ta, start, keys, np.float32(temperature_s),
                                          limit=team.decision_limit())
    ticks, done, decisions, tick, arm, action = (np.asarray(x) for x in out)
    return Rollouts(ticks.astype(np.int64), done, decisions, tick, arm, action)


def best_rollout(learner: NeuralTeamLearner, team: Team, table: TableState, count: int, seed: int = 0,
                 temperature_s: float = TEMPERATURE_S) -> tuple[int, Decisions] | None:
    """The best finished one of ``count`` rollouts (:func:`rollouts`): its makespan [ticks] and
    decisions (tick, arm, action); None when none finishes."""
    found = rollouts(learner, team, table, count, seed, temperature_s)
    i = found.best()
    return None if i is None else (int(found.ticks[i]), found.decided(i))


def rollout_search(learner: NeuralTeamLearner, team: Team, table: TableState, count: int, seed: int = 0,
                   temperature_s: float = TEMPERATURE_S, solver: str = "policy") -> Plan:
    """The best plan of ``count`` rollouts of ``learner`` (:func:`rollouts`) and of its own play
    (:func:`~lvibra.task.play.run`), replayed through the game."""
    check_rollouts(count)
    own = run(team, table, learner, solver)
    if team.done(team.start(table)):
        return own
    best = best_rollout(learner, team, table, count, seed, temperature_s)
    if best is None or (own.done and own.total_s <= team.seconds(best[0])):
        return own
    return record(team, table, best[1], True, best[0], solver)
