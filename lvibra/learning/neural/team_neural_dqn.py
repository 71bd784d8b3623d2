"""Double, n-step DQN of the game of the arms, compiled whole (the central neural learner's
algorithm): what the game's episodes and buffer are, on the core of
:mod:`lvibra.learning.neural.dqn_core` that the one-arm learner (:mod:`lvibra.learning.neural.neural_dqn`)
runs on too.

Top to bottom (the options are :class:`~lvibra.learning.neural.dqn.NeuralConfig`): the runner state (parameters, target
parameters, optimiser state, the replay buffer, the games in flight, the random key), one
iteration (every game takes one decision, the buffer takes the row, then a few gradient
updates), and a chunk of iterations under ``jax.lax.scan``.

The game is a semi-Markov one: one network decides for whichever arm is on turn, and the
reward of a decision is minus the seconds until the next decision of either arm (``ticks *
period``), so with gamma = 1 the return is minus the makespan. A game ends when its task is
done, at the team's decision limit (cut: the target still bootstraps), or when the arm on turn
may do nothing (the arms' conflicts lock them): a lock is terminal and costs
:attr:`NeuralConfig.lock_s`, so that the learned play learns to keep clear of it.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lvibra.learning.neural import team_jax as tj
from lvibra.learning.neural.dqn import NeuralConfig, Schedule, masked_argmax, optimizer
from lvibra.learning.neural.dqn_core import chunk_program, n_step_windows
from lvibra.learning.neural.neural_net import REWARD_SCALE
from lvibra.learning.neural.team_jax import JaxState, JaxTeam
from lvibra.learning.neural.team_neural_net import (
    TeamArrays,
    TeamQNet,
    features,
    q_values,
)


class Buffer(NamedTuple):
    """Replay rows ``(T, E, ...)``: one decision of every game per row. The mask of each state
    is kept beside it (the arm on turn's, ``(T, E, N + 4)``): an update then computes no mask."""

    state: JaxState
    mask: jax.Array
    action: jax.Array
    reward: jax.Array
    """Minus the seconds to the next decision (and the lock's cost), over REWARD_SCALE."""
    after: JaxState
    after_mask: jax.Array
    terminal: jax.Array
    """The task is done, or the arms are locked: nothing to bootstrap from."""
    cut: jax.Array
    """The game ended at this decision (terminal, or cut off at the decision limit)."""


class Runner(NamedTuple):
    """Everything a run carries from one iteration to the next."""

    params: Any
    target: Any
    opt_state: Any
    env: JaxState
    decisions: jax.Array
    """(E,) decisions of each game so far."""
    elapsed: jax.Array
    """(E,) ticks of each game so far."""
    buffer: Buffer
    head: jax.Array
    filled: jax.Array
    key: jax.Array
    iteration: jax.Array
    finished: jax.Array
    """Training games whose task got done so far."""
    makespans: jax.Array
    """Their makespans summed [s] (float32: a figure to report, not to learn from)."""
    locks: jax.Array
    """Training games that ended in a lock so far."""


def _fresh(jt: JaxTeam, key: jax.Array, games: int) -> JaxState:
    """``games`` start states over random tables with a piece, both arms at home."""
    return jax.vmap(tj.start, in_axes=(None, 0))(jt, tj.random_table(key, jt.n_cells, (games,)))


def _masks(jt: JaxTeam, states: JaxState) -> tuple[jax.Array, jax.Array]:
    """(B,) the arm on turn (0 where none) and (B, N + 4) its mask."""
    k = jnp.maximum(jax.vmap(tj.turn)(states), 0)
    return k, jax.vmap(tj.mask, in_axes=(None, 0, 0))(jt, states, k)


def init_runner(config: NeuralConfig, jt: JaxTeam, ta: TeamArrays) -> Runner:
    """A fresh run: parameters from the seed, every game at its start, an empty buffer."""
    return _init(config.program_options(), jax.random.PRNGKey(config.seed), jt, ta)  # type: ignore[no-any-return]


@functools.partial(jax.jit, static_argnums=0)
def _init(config: NeuralConfig, key: jax.Array, jt: JaxTeam, ta: TeamArrays) -> Runner:
    # Jitted whole: op by op, the first call would compile each of its many small ops apart.
    net = TeamQNet(config.hidden)
    key, k_init, k_env = jax.random.split(key, 3)
    probe = _fresh(jt, k_init, 1)
    k0, mask0 = _masks(jt, probe)
    params = net.init(k_init, *features(jt, ta, jax.tree.map(lambda x: x[0], probe), k0[0], mask0[0]))
    E, T = config.envs, config.buffer_rows
    env = _fresh(jt, k_env, E)
    rows = jax.tree.map(lambda x: jnp.zeros((T, *x.shape), x.dtype), env)
    masks = jnp.zeros((T, E, jt.n_actions), bool)
    buffer = Buffer(rows, masks, jnp.zeros((T, E), jnp.int32), jnp.zeros((T, E), jnp.float32), rows, masks,
                    jnp.zeros((T, E), bool), jnp.zeros((T, E), bool))
    i32 = jnp.int32
    zeros = jnp.zeros(E, i32)
    return Runner(params, params, optimizer(config).init(params), env, zeros, zeros, buffer, i32(0), i32(0), key,
                  i32(0), i32(0), jnp.float32(0.0), i32(0))


def _batch_features(jt: JaxTeam, ta: TeamArrays, states: JaxState, mask: jax.Array) -> tuple[jax.Array, ...]:
    """The features of a batch of decision states with their masks (the network takes the
    leading batch axis as it is)."""
    k = jnp.maximum(jax.vmap(tj.turn)(states), 0)
    return jax.vmap(features, in_axes=(None, None, 0, 0, 0))(jt, ta, states, k, mask)  # type: ignore[no-any-return]


def _sample(config: NeuralConfig, runner: Runner, key: jax.Array) -> tuple[Any, ...]:
    """A batch of n-step windows: (states, their masks, actions, returns, bootstrap states, their
    masks, bootstrap?)."""
    b = runner.buffer
    w = n_step_windows(config, runner, b.reward, b.cut, key)
    rows, col, end_row = w.rows, w.col, w.end_row
    state = jax.tree.map(lambda x: x[rows, col], b.state)
    boot = jax.tree.map(lambda x: x[end_row, col], b.after)
    return (state, b.mask[rows, col], b.action[rows, col], w.ret, boot, b.after_mask[end_row, col],
            ~b.terminal[end_row, col])


def make_chunk(config: NeuralConfig) -> Any:
    """The jitted function ``(Runner, JaxTeam, TeamArrays) -> Runner`` of one chunk of
    ``config.chunk`` iterations. One compiled program per options and grid, shared by every
    run of the process: the seed is in the runner's key and the run's length in its
    :class:`Schedule`, not in the program, so runs that differ only in their seed or their
    steps share it."""
    program, schedule = _chunk_program(config.program_options()), config.schedule()
    return lambda runner, jt, ta: program(runner, jt, ta, schedule)


@functools.cache
def _chunk_program(config: NeuralConfig) -> Any:
    net = TeamQNet(config.hidden)
    E = config.envs

    def env_step(runner: Runner, key: jax.Array, jt: JaxTeam, ta: TeamArrays, schedule: Schedule) -> Runner:
        k_u, k_explore, k_reset = jax.random.split(key, 3)
        eps = config.epsilon(runner.iteration, schedule)
        env = runner.env
        _, mask = _masks(jt, env)
        greedy = masked_argmax(q_values(net, runner.params, *_batch_features(jt, ta, env, mask)), mask)
        uniform = masked_argmax(jax.random.uniform(k_u, mask.shape), mask)
        action = jnp.where(jax.random.uniform(k_explore, (E,)) < eps, uniform, greedy)
        after, ticks, done = jax.vmap(tj.step, in_axes=(None, 0, 0))(jt, env, action)
        after_mask = _masks(jt, after)[1]
        locked = ~done & ~after_mask.any(1)
        decisions, elapsed = runner.decisions + 1, runner.elapsed + ticks
        reward = -(ticks * ta.period + jnp.where(locked, config.lock_s, 0.0)) / REWARD_SCALE
        terminal = done | locked
        cut = terminal | (decisions >= ta.limit)
        b, h = runner.buffer, runner.head
        put = functools.partial(jax.tree.map, lambda rows, x: rows.at[h].set(x))
        buffer = Buffer(put(b.state, env), b.mask.at[h].set(mask), b.action.at[h].set(action),
                        b.reward.at[h].set(reward), put(b.after, after), b.after_mask.at[h].set(after_mask),
                        b.terminal.at[h].set(terminal), b.cut.at[h].set(cut))
        fresh = _fresh(jt, k_reset, E)
        env = jax.tree.map(lambda new, old: jnp.where(cut.reshape(cut.shape + (1,) * (old.ndim - 1)), new, old),
                           fresh, after)
        return runner._replace(
            env=env, decisions=jnp.where(cut, 0, decisions), elapsed=jnp.where(cut, 0, elapsed), buffer=buffer,
            head=(h + 1) % config.buffer_rows, filled=jnp.minimum(runner.filled + 1, config.buffer_rows),
            finished=runner.finished + done.sum(), makespans=runner.makespans + jnp.where(done, elapsed, 0).sum() * ta.period,
            locks=runner.locks + locked.sum())

    def rate(params: Any, target: Any, batch: tuple[Any, ...], context: tuple[JaxTeam, TeamArrays]) -> tuple[jax.Array, ...]:
        jt, ta = context
        state, mask, action, ret, boot_state, boot_mask, bootstrap = batch
        q = jnp.take_along_axis(q_values(net, params, *_batch_features(jt, ta, state, mask)), action[:, None], axis=1)[:, 0]
        seen = _batch_features(jt, ta, boot_state, boot_mask)
        return q, q_values(net, params, *seen), q_values(net, target, *seen), boot_mask, ret, bootstrap

    program = chunk_program(config, lambda runner, key, context, schedule: env_step(runner, key, context[0], context[1], schedule),
                            lambda runner, key: _sample(config, runner, key), rate)
    return lambda runner, jt, ta, schedule: program(runner, (jt, ta), schedule)


@functools.cache
def make_evaluate(hidden: int) -> Any:
    """The jitted greedy play ``(params, states, JaxTeam, TeamArrays) -> (makespan [s],
    finished)`` of a batch of start states, each for at most the decision limit."""
    net = TeamQNet(hidden)
    return jax.jit(jax.vmap(lambda p, s, jt, ta: greedy_play(net, p, jt, ta, s), in_axes=(None, 0, None, None)))


def greedy_play(net: TeamQNet, params: Any, jt: JaxTeam, ta: TeamArrays, state: JaxState) -> tuple[jax.Array, jax.Array]:
    """Greedy play of one start state: (makespan [s], finished). A play that locks or reaches
    the decision limit is unfinished (its time is where it stopped)."""

    def allowed(s: JaxState) -> tuple[jax.Array, jax.Array]:
        k = jnp.maximum(tj.turn(s), 0)
        return k, tj.mask(jt, s, k)

    Carry = tuple[JaxState, jax.Array, jax.Array, jax.Array, jax.Array]  # state, turn, mask, ticks, decisions

    def body(carry: Carry) -> Carry:
        s, k, mask, ticks, decisions = carry
        action = masked_argmax(q_values(net, params, *features(jt, ta, s, k, mask)), mask)
        s, dt, _ = tj.step(jt, s, action)
        return (s, *allowed(s), ticks + dt, decisions + 1)  # the mask carried: computed once per decision

    def going(carry: Carry) -> jax.Array:
        s, _, mask, _, decisions = carry
        return ~tj.done(s) & (decisions < ta.limit) & mask.any()

    end, _, _, ticks, _ = jax.lax.while_loop(going, body, (state, *allowed(state), jnp.int32(0), jnp.int32(0)))
    return ticks * ta.period, tj.done(end)
