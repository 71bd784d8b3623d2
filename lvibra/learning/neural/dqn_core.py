"""The one n-step double-DQN core of the compact learners, compiled whole: the n-step sampler
over the replay buffer, the double-DQN loss, the gradient update with its target network, and
the chunk of iterations under ``jax.lax.scan``.

A learner supplies what differs between one arm and several: what one iteration does to the
episodes in flight and what the buffer keeps of them (its ``env_step``), and how its network
rates a batch of the states it kept (its ``rate``). One arm (:mod:`lvibra.learning.neural.neural_dqn`)
steps the cell MDP; several arms (:mod:`lvibra.learning.neural.team_neural_dqn`) step the game, one
network deciding for whichever arm is on turn.

The runner a learner keeps is a NamedTuple with at least ``params``, ``target``, ``opt_state``,
``head``, ``filled``, ``key`` and ``iteration``; its buffer rows are ``(T, E, ...)``, one step
of every episode per row, with the step's ``reward`` and whether the episode ended there
(``cut``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from lvibra.learning.neural.dqn import NeuralConfig, Schedule, masked_argmax, optimizer

Rate = Callable[[Any, Any, Any, Any], tuple[jax.Array, ...]]
"""``rate(params, target, batch, context)`` -> (Q(s, a) of the online network, the online
network's Q-values of the bootstrap states, the target network's, the bootstrap states' masks,
the n-step returns, bootstrap?): the arguments of :func:`double_dqn_loss`."""


class Windows(NamedTuple):
    """A batch of n-step windows of the buffer."""

    rows: jax.Array
    """(B,) the row of each window's first step."""
    col: jax.Array
    """(B,) its episode (the buffer's column)."""
    ret: jax.Array
    """(B,) the rewards summed over the window, up to the step where its episode ended."""
    end_row: jax.Array
    """(B,) the row of the window's last step: the bootstrap state is what followed it."""


def n_step_windows(options: NeuralConfig, runner: Any, reward: jax.Array, cut: jax.Array, key: jax.Array) -> Windows:
    """``options.batch`` windows of ``options.n_step`` steps, each starting at a random row old
    enough to have its whole window in the buffer, in a random episode."""
    k_age, k_env = jax.random.split(key)
    n, T, B = options.n_step, options.buffer_rows, options.batch
    age = jax.random.randint(k_age, (B,), n - 1, jnp.maximum(runner.filled, n))
    col = jax.random.randint(k_env, (B,), 0, options.envs)
    rows = (runner.head - 1 - age) % T
    window = (rows[:, None] + jnp.arange(n)[None, :]) % T  # (B, n): the next n steps of that episode
    ended = cut[window, col[:, None]]
    alive = jnp.concatenate([jnp.ones((B, 1), bool), ~jnp.cumsum(ended, 1)[:, :-1].astype(bool)], 1)
    ret = jnp.sum(reward[window, col[:, None]] * alive, 1)
    last = jnp.where(ended.any(1), jnp.argmax(ended, 1), n - 1)
    return Windows(rows, col, ret, window[jnp.arange(B), last])


def double_dqn_loss(q: jax.Array, q_boot: jax.Array, q_boot_target: jax.Array, boot_mask: jax.Array,
                    ret: jax.Array, bootstrap: jax.Array) -> jax.Array:
    """Huber loss of Q(s, a) against the n-step return plus, where the window bootstraps, the
    target network's value of the online network's best allowed action there (double DQN:
    the online network picks, the target network rates)."""
    best = masked_argmax(q_boot, boot_mask)
    boot = jnp.take_along_axis(q_boot_target, best[:, None], axis=1)[:, 0]
    goal = jax.lax.stop_gradient(ret + jnp.where(bootstrap, boot, 0.0))
    return jnp.mean(optax.huber_loss(q, goal))


def chunk_program(options: NeuralConfig, env_step: Callable[[Any, jax.Array, Any, Schedule], Any],
                  sample: Callable[[Any, jax.Array], Any],
                  rate: Rate) -> Any:
    """The jitted ``(runner, context, schedule) -> runner`` of ``options.chunk`` iterations:
    each steps every episode once (``env_step(runner, key, context, schedule)``) and, once the
    buffer holds two windows, takes ``options.updates`` gradient updates on batches of
    ``sample(runner, key)``, rated by ``rate(params, target, batch, context)`` -> (Q(s, a),
    online Q of the bootstrap states, target Q of them, their masks, the n-step returns,
    bootstrap?)."""

    def loss(params: Any, target: Any, batch: Any, context: Any) -> jax.Array:
        return double_dqn_loss(*rate(params, target, batch, context))

    def update(runner: Any, key: jax.Array, context: Any, schedule: Schedule) -> Any:
        grads = jax.grad(loss)(runner.params, runner.target, sample(runner, key), context)
        changes, opt_state = optimizer(options, schedule).update(grads, runner.opt_state, runner.params)
        params = optax.apply_updates(runner.params, changes)
        target = optax.incremental_update(params, runner.target, options.tau)
        return runner._replace(params=params, target=target, opt_state=opt_state)

    def chunk(runner: Any, context: Any, schedule: Schedule) -> Any:
        def iteration(r: Any, _: None) -> tuple[Any, None]:
            key, k_env, k_update = jax.random.split(r.key, 3)
            r = env_step(r._replace(key=key), k_env, context, schedule)

            def updates(rr: Any) -> Any:
                return jax.lax.fori_loop(
                    0, options.updates, lambda i, x: update(x, jax.random.fold_in(k_update, i), context, schedule), rr)

            r = jax.lax.cond(r.filled >= 2 * options.n_step, updates, lambda rr: rr, r)
            return r._replace(iteration=r.iteration + 1), None

        return jax.lax.scan(iteration, runner, None, length=options.chunk)[0]  # type: ignore[attr-defined]

    return jax.jit(chunk)
