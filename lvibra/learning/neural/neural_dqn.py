"""Double, n-step DQN with action masks, compiled whole (the compact learner's algorithm): what
the cell MDP's episodes and the buffer are, on the one core of :mod:`lvibra.learning.neural.dqn_core`
(its sampler, loss, update and scan), which the learner of several arms runs on too.

Top to bottom: the runner state (every array a run
carries: parameters, target parameters, optimiser state, the replay buffer, the episodes in
flight, the random key), one iteration (all episodes take one step, the buffer takes the row,
then a few gradient updates), and a chunk of iterations under ``jax.lax.scan``. A chunk is the
unit between which a run reports progress, evaluates and checkpoints; the chunk function is the
same whatever happens between chunks, so a resumed run computes what an uninterrupted one does.

Why DQN: the cell is deterministic and its reward is the real time, so the Bellman target is
exact up to the network; a replay buffer re-uses every executed step many times, and the
double estimator with n-step returns carries a task's time back over its 20-60 steps. The
replay buffer keeps whole rows of all episodes, ``(T, E)``, so an n-step window is a slice
along time of one episode's column.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lvibra.learning.modes import Architecture
from lvibra.learning.neural import jax_cell
from lvibra.learning.neural.dqn import NeuralConfig, Schedule, masked_argmax, optimizer
from lvibra.learning.neural.dqn_core import chunk_program, n_step_windows
from lvibra.learning.neural.jax_cell import CellArrays, CellState
from lvibra.learning.neural.neural_net import (
    REWARD_SCALE,
    features,
    network,
    q_values,
)


class Buffer(NamedTuple):
    """Replay rows ``(T, E, ...)``: one step of every episode per row."""

    size: jax.Array
    location: jax.Array
    cells: jax.Array
    action: jax.Array
    reward: jax.Array
    next_location: jax.Array
    next_cells: jax.Array
    done: jax.Array
    cut: jax.Array
    """The episode ended at this step (done, or cut off at its step limit)."""


class Runner(NamedTuple):
    """Everything a run carries from one iteration to the next (saved whole in a checkpoint)."""

    params: Any
    target: Any
    opt_state: Any
    env: CellState
    env_steps: jax.Array
    buffer: Buffer
    head: jax.Array
    filled: jax.Array
    key: jax.Array
    iteration: jax.Array


def init_runner(config: NeuralConfig, arrays: CellArrays) -> Runner:
    """A fresh run: parameters from the seed, every episode reset, an empty buffer."""
    return _init(config.program_options(), jax.random.PRNGKey(config.seed), arrays)  # type: ignore[no-any-return]


@functools.partial(jax.jit, static_argnums=0)
def _init(config: NeuralConfig, key: jax.Array, arrays: CellArrays) -> Runner:
    # Jitted whole: op by op, the first call would compile each of its many small ops apart.
    net = network(config.architecture, arrays.n_max, config.hidden)
    key, k_init, k_env = jax.random.split(key, 3)
    probe = jax_cell.reset(k_init, arrays)
    params = net.init(k_init, *features(arrays, probe))
    env = jax.vmap(jax_cell.reset, in_axes=(0, None))(jax.random.split(k_env, config.envs), arrays)
    T, E, n = config.buffer_rows, config.envs, arrays.n_max
    i32 = jnp.int32
    buffer = Buffer(jnp.zeros((T, E), i32), jnp.zeros((T, E), i32), jnp.zeros((T, E, n), jnp.int8),
                    jnp.zeros((T, E), i32), jnp.zeros((T, E), jnp.float32), jnp.zeros((T, E), i32),
                    jnp.zeros((T, E, n), jnp.int8), jnp.zeros((T, E), bool), jnp.zeros((T, E), bool))
    return Runner(params, params, optimizer(config).init(params), env, jnp.zeros(E, i32), buffer,
                  i32(0), i32(0), key, i32(0))


def make_chunk(config: NeuralConfig, n_max: int) -> Any:
    """The jitted function ``(Runner, CellArrays) -> Runner`` of one chunk of ``config.chunk``
    iterations over grids padded to ``n_max`` cells. One compiled program per options and
    shapes, shared by every run of the process: the seed is in the runner's key and the run's
    length in its :class:`Schedule`, not in the program, so runs that differ only in their
    seed or their steps share it."""
    program, schedule = _chunk_program(config.program_options(), n_max), config.schedule()
    return lambda runner, arrays: program(runner, arrays, schedule)


@functools.cache
def _chunk_program(config: NeuralConfig, n_max: int) -> Any:
    net = network(config.architecture, n_max, config.hidden)
    offered = jax.vmap(jax_cell.offered_mask, in_axes=(None, 0))

    def q_batch(arrays: CellArrays, params: Any, states: CellState) -> jax.Array:
        return jax.vmap(lambda s: q_values(net, params, arrays, s))(states)

    def act(arrays: CellArrays, runner: Runner, key: jax.Array, schedule: Schedule) -> jax.Array:
        eps = config.epsilon(runner.iteration, schedule)
        eps = jnp.where(runner.env_steps == 0, jnp.maximum(eps, config.explore_first), eps)
        mask = offered(arrays, runner.env)
        greedy = masked_argmax(q_batch(arrays, runner.params, runner.env), mask)
        k_u, k_explore = jax.random.split(key)
        uniform = masked_argmax(jax.random.uniform(k_u, mask.shape), mask)
        return jnp.where(jax.random.uniform(k_explore, greedy.shape) < eps, uniform, greedy)

    def env_step(arrays: CellArrays, runner: Runner, key: jax.Array, schedule: Schedule) -> Runner:
        k_act, k_reset = jax.random.split(key)
        action = act(arrays, runner, k_act, schedule)
        env = runner.env
        after, reward = jax.vmap(jax_cell.step, in_axes=(None, 0, 0))(arrays, env, action)
        finished = jax.vmap(jax_cell.done)(after)
        steps = runner.env_steps + 1
        cut = finished | (steps >= arrays.step_limit[env.size])
        b, h = runner.buffer, runner.head
        buffer = Buffer(b.size.at[h].set(env.size), b.location.at[h].set(env.location),
                        b.cells.at[h].set(env.cells.astype(jnp.int8)), b.action.at[h].set(action),
                        b.reward.at[h].set(reward / REWARD_SCALE), b.next_location.at[h].set(after.location),
                        b.next_cells.at[h].set(after.cells.astype(jnp.int8)), b.done.at[h].set(finished),
                        b.cut.at[h].set(cut))
        fresh = jax.vmap(jax_cell.reset, in_axes=(0, None))(jax.random.split(k_reset, config.envs), arrays)
        env = jax.tree.map(lambda new, old: jnp.where(cut.reshape(cut.shape + (1,) * (old.ndim - 1)), new, old),
                           fresh, after)
        return runner._replace(env=env, env_steps=jnp.where(cut, 0, steps), buffer=buffer,
                               head=(h + 1) % config.buffer_rows,
                               filled=jnp.minimum(runner.filled + 1, config.buffer_rows))

    def sample(runner: Runner, key: jax.Array) -> tuple[Any, ...]:
        b = runner.buffer
        w = n_step_windows(config, runner, b.reward, b.cut, key)
        rows, col, end_row = w.rows, w.col, w.end_row
        size = b.size[rows, col]
        state = CellState(size, b.location[rows, col], b.cells[rows, col].astype(jnp.int32))
        boot_state = CellState(size, b.next_location[end_row, col], b.next_cells[end_row, col].astype(jnp.int32))
        return state, b.action[rows, col], w.ret, boot_state, ~b.done[end_row, col]

    def rate(params: Any, target: Any, batch: tuple[Any, ...], arrays: CellArrays) -> tuple[jax.Array, ...]:
        state, action, ret, boot_state, bootstrap = batch
        q = jnp.take_along_axis(q_batch(arrays, params, state), action[:, None], axis=1)[:, 0]
        return (q, q_batch(arrays, params, boot_state), q_batch(arrays, target, boot_state),
                offered(arrays, boot_state), ret, bootstrap)

    return chunk_program(config, lambda runner, key, arrays, schedule: env_step(arrays, runner, key, schedule),
                         sample, rate)


def make_evaluate(config: NeuralConfig, n_max: int) -> Any:
    """The jitted greedy play ``(params, states, CellArrays) -> (seconds, finished)`` of a
    batch of start states, each for at most its grid's step limit (no exploration); one
    program per network, whatever the training options."""
    return _evaluate_program(config.architecture, config.hidden, n_max)


@functools.cache
def _evaluate_program(architecture: Architecture, hidden: int, n_max: int) -> Any:
    net = network(architecture, n_max, hidden)
    return jax.jit(jax.vmap(lambda p, s, a: greedy_play(net, p, a, s), in_axes=(None, 0, None)))


def greedy_play(net: Any, params: Any, arrays: CellArrays, state: CellState) -> tuple[jax.Array, jax.Array]:
    """Greedy play of one start state: (task time [s], finished)."""
    limit = arrays.step_limit[state.size]

    def body(carry: tuple[CellState, jax.Array, jax.Array]) -> tuple[CellState, jax.Array, jax.Array]:
        s, seconds, steps = carry
        action = masked_argmax(q_values(net, params, arrays, s), jax_cell.offered_mask(arrays, s))
        s, reward = jax_cell.step(arrays, s, action)
        return s, seconds - reward, steps + 1

    def going(carry: tuple[CellState, jax.Array, jax.Array]) -> jax.Array:
        s, _, steps = carry
        return ~jax_cell.done(s) & (steps < limit)

    end, seconds, _ = jax.lax.while_loop(going, body, (state, jnp.float32(0.0), jnp.int32(0)))
    return seconds, jax_cell.done(end)
