"""What the compact learners' DQN runs share: the options (:class:`NeuralConfig`, one for any
number of arms), the optimiser and the networks' dense stacks (the algorithm they share is
:mod:`lvibra.learning.neural.dqn_core`). One arm (:mod:`lvibra.learning.neural.neural_dqn`) and
several arms (:mod:`lvibra.learning.neural.team_neural_dqn`) each read the options that concern it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple, Self

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from lvibra.errors import ParameterError
from lvibra.learning.identity import is_int, is_number
from lvibra.learning.modes import Architecture, choose


class Schedule(NamedTuple):
    """The terms of a run's schedules that depend on its length. A chunk program takes them as
    values, not constants, so runs that differ only in their length (or seed) share one
    compiled program."""

    explore: np.float32
    """Iterations of the exploration phase (float32, at least 1)."""
    updates: np.int32
    """Gradient updates of the whole run (int32), over which the step size falls."""


@dataclass(frozen=True)
class NeuralConfig:
    """Options of a compact-learner run, double n-step DQN over jitted episodes, on one arm or
    several (each docstring is the CLI help)."""

    steps: int = 1_000_000
    """Environment steps (two arms: decisions) of the run, all episodes together (rounded up to
    whole chunks)."""
    envs: int = 256
    """Episodes stepped at once."""
    batch: int = 512
    """Transitions per gradient update."""
    updates: int = 4
    """Gradient updates per iteration (each iteration steps every episode once)."""
    n_step: int = 8
    """Steps of the return before the target network's estimate is used."""
    buffer_rows: int = 256
    """Replay rows kept (each holds one step of every episode)."""
    learning_rate: float = 1e-3
    """Adam's step size at the start; it falls linearly to 5% of it at the end."""
    tau: float = 0.01
    """Polyak rate of the target network per update."""
    epsilon_start: float = 1.0
    """Exploration at the start (a uniform choice among the offered actions)."""
    epsilon_end: float = 0.02
    """Exploration after the exploration phase."""
    explore_fraction: float = 0.3
    """Share of the run over which exploration falls from start to end."""
    hidden: int = 64
    """Width of the network's hidden layers."""
    chunk: int = 100
    """Iterations per compiled chunk (progress, evaluation and checkpoints come between chunks)."""
    seed: int = 0
    """Seed of parameters, tables and exploration."""
    explore_first: float = 0.5
    """One arm: exploration of an episode's first decision all run long (exploring starts: the
    first piece is the one-arm task's real choice, and the values of the moves not taken would
    go stale without it)."""
    architecture: Architecture = Architecture.CELLS
    """One arm: cells (shared across cells, any grid) or mlp (the paper's MLP over the state);
    several arms have the cells network."""
    lock_s: float = 30.0
    """Several arms: what a lock of the arms costs [s] (a game where the arm on turn may do nothing)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "architecture", choose(Architecture, self.architecture, "architecture"))
        for name in ("steps", "envs", "batch", "updates", "n_step", "buffer_rows", "hidden", "chunk"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise ParameterError(name, f"= {value!r} must be an integer >= 1")
        checks = (
            ("steps", self.steps <= 10**10, "must be at most 10^10"),
            ("seed", is_int(self.seed) and self.seed >= 0, "must be an integer >= 0"),
            ("buffer_rows", self.buffer_rows > self.n_step, f"must exceed n_step = {self.n_step}"),
            ("learning_rate", is_number(self.learning_rate) and 0 < self.learning_rate < 1, "must be in (0, 1)"),
            ("tau", is_number(self.tau) and 0 < self.tau <= 1, "must be in (0, 1]"),
            ("epsilon_start", is_number(self.epsilon_start) and 0 <= self.epsilon_start <= 1, "must be in [0, 1]"),
            ("epsilon_end", is_number(self.epsilon_end) and 0 <= self.epsilon_end <= self.epsilon_start,
             "must be in [0, epsilon_start]"),
            ("explore_fraction", is_number(self.explore_fraction) and 0 < self.explore_fraction <= 1,
             "must be in (0, 1]"),
            ("explore_first", is_number(self.explore_first) and 0 <= self.explore_first <= 1, "must be in [0, 1]"),
            ("lock_s", is_number(self.lock_s) and 0 <= self.lock_s <= 1e4, "must be in [0, 10^4] s"),
        )
        for name, ok, bound in checks:
            if not ok:
                raise ParameterError(name, f"= {getattr(self, name)!r} {bound}")

    @property
    def iterations(self) -> int:
        """Iterations of the run: the steps over the episodes, up to whole chunks."""
        return math.ceil(self.steps / (self.envs * self.chunk)) * self.chunk

    @property
    def chunks(self) -> int:
        """Chunks of the run."""
        return self.iterations // self.chunk

    def program_options(self) -> Self:
        """These options with the seed and the length set aside: all that a run's compiled
        programs depend on (the seed reaches them in the runner's key, the length in its
        :class:`Schedule`), so runs that differ only in those share one program."""
        return dataclasses.replace(self, seed=0, steps=1)

    def schedule(self) -> Schedule:
        """The run-length terms of this run's schedules, as the values its chunk program takes."""
        return Schedule(np.float32(max(1.0, self.explore_fraction * self.iterations)),
                        np.int32(self.iterations * self.updates))

    def epsilon(self, iteration: jax.Array, schedule: Schedule) -> jax.Array:
        """The exploration rate at ``iteration``: linear from start to end over the exploration
        phase, then constant."""
        return jax.numpy.maximum(self.epsilon_end, self.epsilon_start -
                                 (self.epsilon_start - self.epsilon_end) * iteration / schedule.explore)

    def to_dict(self) -> dict[str, Any]:
        """The options as JSON values."""
        return {k: (v.value if hasattr(v, "value") else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class NeuralProgress:
    """A snapshot of a running compact-learner run (one arm or several), after a chunk, with
    the latest evaluation of greedy play on its held-out tables."""

    steps: int
    """Environment steps done (several arms: decisions), all episodes together."""
    total: int
    """Steps of the run."""
    finished: float = 0.0
    """Share of the held-out tables greedy play finished (one arm: over every grid size)."""
    mean: dict[str, float] = field(default_factory=dict)
    """One arm, per grid size: greedy task time over the optimum on the held-out tables."""
    mean_s: float = math.nan
    """Several arms: mean makespan [s] of greedy play over the held-out tables it finished."""
    train_mean_s: float = math.nan
    """Several arms: mean makespan [s] of the training games finished since the last report (exploring)."""
    locks: int = 0
    """Several arms: training games that ended in a lock of the arms so far."""


def optimizer(options: NeuralConfig, schedule: Schedule | None = None) -> optax.GradientTransformation:
    """Adam on gradients clipped to norm 10, its step size falling linearly to 5% over the
    ``schedule.updates`` updates of the run (the options' own run when None)."""
    start = options.learning_rate
    end = start * 0.05
    total = (options.schedule() if schedule is None else schedule).updates

    def step_size(count: jax.Array) -> jax.Array:  # optax.linear_schedule, with a traced length
        return (start - end) * (1 - jnp.clip(count, 0, total) / total) + end

    return optax.chain(optax.clip_by_global_norm(10.0), optax.adam(step_size))


def mlp(widths: Sequence[int], x: jax.Array, name: str) -> jax.Array:
    """Dense layers of ``widths`` named ``name_0``, ``name_1``, ..., ReLU between them (a flax
    submodule stack; call it inside an ``nn.compact`` method)."""
    for i, width in enumerate(widths):
        x = nn.Dense(width, name=f"{name}_{i}")(x)
        if i < len(widths) - 1:
            x = nn.relu(x)
    return x


def masked_argmax(q: jax.Array, mask: jax.Array) -> jax.Array:
    """The best action among ``mask`` (the lowest index among ties)."""
    return jnp.argmax(jnp.where(mask, q, -jnp.inf), axis=-1)


PARAM = "param/"
"""Prefix of the arrays of a policy file that hold the network's parameters."""


def param_arrays(params: Any) -> dict[str, np.ndarray]:
    """A network's parameters as float32 arrays named ``param/<module>/<leaf>``."""
    from flax import traverse_util

    return {PARAM + key: np.asarray(value, dtype=np.float32)
            for key, value in traverse_util.flatten_dict(params, sep="/").items()}


def params_of(arrays: dict[str, np.ndarray]) -> Any:
    """The parameters held by :func:`param_arrays`' arrays; ValueError when there are none or
    any is not finite float32."""
    from flax import traverse_util

    flat = {k[len(PARAM):]: v for k, v in arrays.items() if k.startswith(PARAM)}
    if not flat or any(v.dtype != np.float32 or not np.all(np.isfinite(v)) for v in flat.values()):
        raise ValueError("its parameters are missing or not finite float32")
    return traverse_util.unflatten_dict(flat, sep="/")


def params_fit(want: Any, params: Any) -> bool:
    """Whether ``params`` have the tree, shapes and dtypes of ``want`` (e.g. a network's
    ``jax.eval_shape`` of its ``init``)."""
    shapes = [(v.shape, v.dtype) for v in jax.tree.leaves(want)]
    return str(jax.tree.structure(want)) == str(jax.tree.structure(params)) and \
        shapes == [(v.shape, v.dtype) for v in jax.tree.leaves(params)]
