"""The central neural learner of the game of the arms (any number): train it (:func:`train_team_neural`), play
it (:class:`NeuralTeamLearner`, a :class:`~lvibra.learning.team_learner.TeamLearner`), keep it
as named arrays and rebuild it (:meth:`NeuralTeamLearner.arrays`,
:meth:`NeuralTeamLearner.from_arrays`).

One network (:class:`~lvibra.learning.neural.team_neural_net.TeamQNet`) decides for whichever arm is
on turn, learned by double n-step DQN over the jitted game
(:mod:`lvibra.learning.neural.team_neural_dqn`) from random start tables with a piece, every arm
at home. Between compiled chunks a run plays a fixed set of held-out tables greedily (the learning
curve: their mean makespan [s] and the share finished) and reports progress. The same seed
gives the same parameters, bit for bit.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvibra._version import __version__
from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.modes import Architecture
from lvibra.learning.neural.dqn import NeuralConfig, NeuralProgress
from lvibra.learning.run_control import (
    run_chunks,
    start_run,
)
from lvibra.learning.team_learner import LearnerKind
from lvibra.task.game import GameState, Team, game_digest

OPTIONS = "options"
"""Name of the array that holds the run's options (JSON text)."""
EVAL_TABLES = 256
"""Held-out start tables of the learning curve."""
EVAL_SEED = 1_000_003
"""Seed of the held-out tables (apart from any training seed)."""
GAME_CHUNK = 50
"""Iterations per compiled chunk of a run of several arms (:func:`game_config`; NeuralConfig's
default, 100, is the one-arm cell's): a game's decision costs more than a cell step, so
progress comes about as often."""


def game_config(**options: Any) -> NeuralConfig:
    """The options of a run of several arms: ``options``, with :data:`GAME_CHUNK` iterations per
    chunk unless they say otherwise (``lvibra train`` and ``bench/team_neural.py`` run these)."""
    return NeuralConfig(**{"chunk": GAME_CHUNK, **options})


@dataclass(frozen=True, eq=False)
class NeuralTeamLearner:
    """A learned Q-network that decides for the arm on turn: a Chooser for
    :func:`~lvibra.task.play.run`. It reads a team through its durations and conflict
    table, so it acts on any team whose grid has the shapes it is given (one compiled decision
    per team)."""

    config: NeuralConfig
    params: Any = field(repr=False)
    """The flax parameters (a nested dict of float32 arrays)."""
    curve: dict[str, np.ndarray] = field(default_factory=dict, repr=False, compare=False)
    """The learning curve of its run: ``steps``, ``mean_s`` and ``finished`` (empty once rebuilt)."""
    _compiled: dict[int, tuple[Team, Any, Any]] = field(default_factory=dict, repr=False, compare=False)

    @property
    def kind(self) -> LearnerKind:
        """Always :attr:`LearnerKind.NEURAL`."""
        return LearnerKind.NEURAL

    @property
    def n_values(self) -> int:
        """Parameters of the network."""
        import jax

        return int(sum(np.size(leaf) for leaf in jax.tree.leaves(self.params)))

    def on(self, team: Team) -> tuple[Any, Any, Any]:
        """What a jitted play of ``team`` takes, built at its first use: the JAX arrays of its
        rules and features (:class:`~lvibra.learning.neural.team_jax.JaxTeam`,
        :class:`~lvibra.learning.neural.team_neural_net.TeamArrays`) and the parameters as JAX
        arrays."""
        return self._compile(team)[1]

    def _decider(self, team: Team) -> Any:
        """The jitted greedy choice for ``team``, built at its first decision."""
        return self._compile(team)[2]

    def _compile(self, team: Team) -> tuple[Team, Any, Any]:
        known = self._compiled.get(id(team))
        if known is not None and known[0] is team:
            return known
        import jax
        import jax.numpy as jnp

        from lvibra.learning.neural.dqn import masked_argmax
        from lvibra.learning.neural.team_jax import JaxTeam
        from lvibra.learning.neural.team_neural_net import (
            TeamArrays,
            TeamQNet,
            features,
            q_values,
        )

        jt, ta, net = JaxTeam.of(team), TeamArrays.of(team), TeamQNet(self.config.hidden)
        params = jax.tree.map(jnp.asarray, self.params)

        def decide(params: Any, state: Any, k: Any, mask: Any) -> Any:
            return masked_argmax(q_values(net, params, *features(jt, ta, state, k, mask)), mask)

        fast = jax.jit(decide)
        self._compiled[id(team)] = (team, (jt, ta, params), lambda state, k, mask: fast(params, state, k, mask))
        return self._compiled[id(team)]

    def act(self, team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        """The allowed action of highest Q for arm ``k`` (the first of equals)."""
        from lvibra.learning.neural.team_jax import to_jax

        if not np.any(mask):
            raise LvibraError(f"{team.names[k]} may do nothing now: there is no action to choose")
        return int(self._decider(team)(to_jax(state), np.int32(k), np.asarray(mask, dtype=bool)))

    def __call__(self, team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        """:meth:`act`: a learner is a Chooser."""
        return self.act(team, state, k, mask)

    def arrays(self) -> dict[str, np.ndarray]:
        """The parameters as float32 arrays named ``param/<module>/<leaf>``, and ``options``:
        the run's options as JSON text (a 0-d string array)."""
        from lvibra.learning.neural.dqn import param_arrays

        out = param_arrays(self.params)
        out[OPTIONS] = np.array(json.dumps(self.config.to_dict(), sort_keys=True))
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], n_arms: int) -> NeuralTeamLearner:
        """The learner of :meth:`arrays`, learned for ``n_arms`` arms; ValueError saying what is
        wrong with them."""
        from lvibra.learning.neural.dqn import params_of

        if OPTIONS not in arrays or arrays[OPTIONS].dtype.kind != "U" or arrays[OPTIONS].shape != ():
            raise ValueError(f"it has no {OPTIONS} text, which a neural policy of several arms holds")
        try:
            config = NeuralConfig(**json.loads(str(arrays[OPTIONS])))
        except (TypeError, ValueError, LvibraError) as exc:
            raise ValueError(f"its {OPTIONS} are not a run's options ({exc})") from None
        learner = cls(config, params_of(arrays))
        _check_shapes(learner, n_arms)
        return learner


def _check_shapes(learner: NeuralTeamLearner, n_arms: int) -> None:
    """ValueError unless the parameters are exactly what a network of the recorded width takes
    for ``n_arms`` arms (the shapes do not depend on the grid)."""
    import jax
    import jax.numpy as jnp

    from lvibra.learning.neural.dqn import params_fit
    from lvibra.learning.neural.team_neural_net import TeamQNet, cell_features, global_features

    net = TeamQNet(learner.config.hidden)
    n = 1
    want = jax.eval_shape(lambda: net.init(jax.random.PRNGKey(0), jnp.zeros((n, cell_features(n_arms))),
                                           jnp.zeros(global_features(n_arms)), jnp.zeros(n)))
    if not params_fit(want, learner.params):
        raise ValueError(f"its parameters do not fit a network of width {learner.config.hidden} for {n_arms} arms")


def held_out_starts(team: Team, count: int = EVAL_TABLES, seed: int = EVAL_SEED) -> Any:
    """A batch of ``count`` seeded start states (random tables with a piece, every arm at
    home), the same for every run on the grid."""
    import jax

    from lvibra.learning.neural import team_jax as tj

    jt = tj.JaxTeam.of(team)
    return tj.batched_start(jt, tj.random_table(jax.random.PRNGKey(seed), jt.n_cells, (count,)))


def train_team_neural(team: Team, config: NeuralConfig,
                      progress: Callable[[NeuralProgress], None] | None = None,
                      checkpoint: Path | None = None, resume: bool = False,
                      checkpoint_every: float = 30.0) -> NeuralTeamLearner:
    """Train the central neural learner on ``team``'s game with ``config``; ``progress`` after
    every chunk (with the latest held-out evaluation, some 20 of them per run).

    With a ``checkpoint`` path the run writes its whole state there every ``checkpoint_every``
    seconds and, on a stopping signal, at the next chunk boundary before it raises
    TrainingInterrupted; ``resume`` continues from that file (checked to be of this game and
    these options) to the same parameters an uninterrupted run learns. The caller holds the
    output's lock (:func:`lvibra.learning.tabular.checkpoint.output_lock`) and removes the checkpoint
    once the policy is written."""
    import jax

    from lvibra.learning.neural.team_jax import JaxTeam
    from lvibra.learning.neural.team_neural_dqn import init_runner, make_chunk, make_evaluate
    from lvibra.learning.neural.team_neural_net import TeamArrays

    if config.architecture is not Architecture.CELLS:
        raise ParameterError("architecture", f"= {config.architecture.value!r}: the learner of several arms has the "
                             "cells network (the paper's MLP is for one arm)")
    identity = _run_identity(team, config)
    jt, ta = JaxTeam.of(team), TeamArrays.of(team)
    runner, curve = start_run(identity, checkpoint, resume, lambda: init_runner(config, jt, ta),
                              {"steps": [], "mean_s": [], "finished": []})
    chunk, evaluate = make_chunk(config), make_evaluate(config.hidden)
    starts = held_out_starts(team)
    seen, spans = int(runner.finished), float(runner.makespans)

    def evaluated(runner: Any, steps: int) -> None:
        seconds, ended = (np.asarray(x) for x in evaluate(runner.params, starts, jt, ta))
        curve["steps"].append(steps)
        curve["mean_s"].append(float(seconds[ended].mean()) if ended.any() else float("nan"))
        curve["finished"].append(float(ended.mean()))

    def report(runner: Any, steps: int) -> None:
        nonlocal seen, spans
        assert progress is not None
        finished, makespans = int(runner.finished), float(runner.makespans)
        recent = (makespans - spans) / (finished - seen) if finished > seen else float("nan")
        seen, spans = finished, makespans
        progress(NeuralProgress(steps, config.chunks * config.chunk * config.envs,
                                curve["finished"][-1] if curve["finished"] else 0.0,
                                mean_s=curve["mean_s"][-1] if curve["mean_s"] else float("nan"),
                                train_mean_s=recent, locks=int(runner.locks)))

    runner = run_chunks(runner, config, lambda r: chunk(r, jt, ta), evaluated, report if progress else None,
                        checkpoint, identity, curve, checkpoint_every, "decisions")
    return NeuralTeamLearner(config, jax.tree.map(lambda x: np.asarray(x, dtype=np.float32), runner.params),
                             {k: np.asarray(v) for k, v in curve.items()})


def _run_identity(team: Team, config: NeuralConfig) -> dict[str, Any]:
    """What a checkpoint of a run on ``team`` with ``config`` must record to resume it."""
    return {"game_digest": game_digest(team), "arms": list(team.names), "cells": team.layout.n_cells,
            "config": config.to_dict(), "lvibra_version": __version__}
