"""Learning in the arms' Markov game (any number of arms, every learner): train a
learner (:func:`train`), keep it in a policy file (:func:`save_team_policy`) and read it back
(:func:`lvibra.learning.policy.load_team_policy`, a Chooser for :func:`~lvibra.task.play.run`). The learners:
:mod:`lvibra.learning.tabular.team_tabular` and :mod:`lvibra.learning.neural.team_neural`.

The file (:mod:`lvibra.learning.policy_file`, read back by :mod:`lvibra.learning.policy`) holds ``meta`` (JSON: the format,
the learner, what it was learned for and how) and the learner's arrays (for the tabular
learners ``states{j}`` and ``q{j}``: the state index and Q-table of table j). What it was
learned for is a :class:`~lvibra.learning.identity.RunIdentity` of several arms: the cell's
name, the digest of its values (:meth:`SharedCellSpec.digest`, the grid included), the grid,
the arms' names, and the digest of the game itself (every activity's duration and the conflict
table), so a policy is refused on another cell, grid or arms, and when a change of lvibra's
motion code changed the game it was learned on (but not for a code change that leaves the game be).

Each learner kind has one trainer and one reader here (:data:`LEARNERS`); a new kind (the
compact learner) adds its entry and the CLI takes it as it is.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from lvibra._version import __version__
from lvibra.cell.shared import SharedCellSpec
from lvibra.errors import ParameterError
from lvibra.learning.identity import RunIdentity
from lvibra.learning.modes import choose
from lvibra.learning.policy_file import TEAM_FORMAT, PolicyMeta, write_policy_file
from lvibra.learning.tabular.team_tabular import TabularLearner, n_tables, train_tabular, view_fields
from lvibra.learning.team_learner import LearnerKind, TeamConfig, TeamLearner
from lvibra.task.game import Team


class _Learner(NamedTuple):
    train: Callable[[Team, LearnerKind, TeamConfig, Callable[[int], None] | None, Path | None, bool], TeamLearner]
    """Trains; its last two arguments: the run's checkpoint path (or None) and whether to resume
    from it (only where ``resumes``)."""
    read: Callable[[PolicyMeta, dict[str, np.ndarray]], TeamLearner]
    """Builds the learner from a file's arrays; ValueError says what is wrong with them."""
    resumes: bool = False
    """The trainer checkpoints its run and resumes it."""


def _read_tabular(meta: PolicyMeta, arrays: dict[str, np.ndarray]) -> TabularLearner:
    """The tabular learner of ``arrays``: ``states{j}`` (S, K) integers, unique rows, and
    ``q{j}`` (S, A) finite floats for each table j; ValueError otherwise."""
    width = len(meta.observation)
    kind = LearnerKind(meta.learner)
    for j in range(n_tables(kind, len(meta.identity.arms))):
        states, q = arrays.get(f"states{j}"), arrays.get(f"q{j}")
        if states is None or q is None:
            raise ValueError(f"it has no states{j} and q{j} arrays, which a {kind} policy holds")
        if states.dtype.kind not in "iu" or q.dtype.kind != "f":
            raise ValueError(f"states{j} holds {states.dtype.name} and q{j} {q.dtype.name}, not integers and floats")
        if states.ndim != 2 or states.shape[1] != width or q.shape != (len(states), meta.n_actions):
            raise ValueError(f"states{j} has shape {states.shape} and q{j} {q.shape}, not (S, {width}) and "
                             f"(S, {meta.n_actions})")
        if not np.isfinite(q).all():
            raise ValueError(f"q{j} holds values that are not finite")
        if len(np.unique(states, axis=0)) != len(states):
            raise ValueError(f"states{j} lists a state twice")
    return TabularLearner.from_arrays(kind, meta.n_actions, width, arrays, len(meta.identity.arms))


def _read_neural(meta: PolicyMeta, arrays: dict[str, np.ndarray]) -> TeamLearner:
    from lvibra.learning.neural.team_neural import NeuralTeamLearner

    return NeuralTeamLearner.from_arrays(arrays, len(meta.identity.arms))


def _train_tabular(team: Team, kind: LearnerKind, config: TeamConfig, progress: Callable[[int], None] | None,
                   _checkpoint: Path | None, _resume: bool) -> TeamLearner:
    """The tabular learners keep no checkpoint (a run is minutes)."""
    return train_tabular(team, kind, config, progress)


def _train_neural(team: Team, kind: LearnerKind, config: TeamConfig, progress: Callable[[int], None] | None,
                  checkpoint: Path | None, resume: bool) -> TeamLearner:
    """The neural learner with its defaults and ``config``'s seed, ``config.episodes`` decisions
    (its own options: :func:`lvibra.learning.neural.team_neural.train_team_neural`)."""
    from lvibra.learning.neural.team_neural import game_config, train_team_neural

    report = None if progress is None else (lambda p: progress(p.steps))
    return train_team_neural(team, game_config(steps=config.episodes, seed=config.seed), report,
                             checkpoint=checkpoint, resume=resume)


LEARNERS: dict[LearnerKind, _Learner] = {
    LearnerKind.INDEPENDENT: _Learner(_train_tabular, _read_tabular),
    LearnerKind.CENTRAL: _Learner(_train_tabular, _read_tabular),
    LearnerKind.NEURAL: _Learner(_train_neural, _read_neural, resumes=True),
}
"""Each learner kind's trainer and reader."""


def observation(kind: LearnerKind, n_cells: int, arms: tuple[str, ...]) -> tuple[str, ...]:
    """What a policy file records of a learner's observation: a tabular learner's integers
    (:func:`view_fields`); none for the neural learner, which reads the whole game."""
    return () if kind is LearnerKind.NEURAL else view_fields(kind, n_cells, arms)


def train(team: Team, kind: LearnerKind | str, config: TeamConfig = TeamConfig(),
          progress: Callable[[int], None] | None = None, checkpoint: Path | None = None,
          resume: bool = False) -> TeamLearner:
    """Train a learner of ``kind`` on ``team``; ``progress(episodes done)`` now and then. The
    neural learner checkpoints its run at ``checkpoint`` (when given) and resumes from it with
    ``resume``; the caller holds the output's lock
    (:func:`lvibra.learning.tabular.checkpoint.output_lock`)."""
    kind = choose(LearnerKind, kind, "learner")
    if kind not in LEARNERS:
        raise ParameterError("learner", f"{kind.value!r} does not learn the game of the arms yet; use one of: "
                             f"{', '.join(k.value for k in LEARNERS)}")
    if resume and not LEARNERS[kind].resumes:
        raise ParameterError("resume", f"is for the neural learner: the {kind} learner keeps no checkpoint "
                             "(train it afresh)")
    return LEARNERS[kind].train(team, kind, config, progress, checkpoint, resume)


def save_team_policy(path: Path | str, learner: TeamLearner, spec: SharedCellSpec, team: Team,
                     config: TeamConfig) -> None:
    """Write ``learner``, learned on ``team`` (built from ``spec``) with ``config``, to
    ``path`` atomically; the same learner and options give the same bytes."""
    episodes, alpha, epsilon = config.episodes, config.alpha, config.epsilon
    if learner.kind is LearnerKind.NEURAL:  # its own options (all of them are in its arrays too)
        own = learner.config  # type: ignore[attr-defined]
        episodes, alpha, epsilon = own.steps, own.learning_rate, own.epsilon_start
    meta = PolicyMeta(RunIdentity.of_game(spec, team), team.n_actions, episodes, alpha, config.seed, __version__,
                      TEAM_FORMAT, learner=learner.kind.value,
                      observation=observation(learner.kind, team.layout.n_cells, team.names), epsilon=epsilon)
    write_policy_file(path, meta.to_dict(), learner.arrays())


def read_learner(meta: PolicyMeta, arrays: dict[str, np.ndarray]) -> TeamLearner:
    """The learner a policy file of several arms holds (its metadata read); ValueError saying
    what is wrong with its arrays or its observation."""
    kind = LearnerKind(meta.learner)
    if meta.observation != observation(kind, meta.identity.rows * meta.identity.cols, meta.identity.arms):
        raise ValueError(f"its observation {', '.join(meta.observation)[:80]} is not the {kind} learner's on its grid")
    return LEARNERS[kind].read(meta, arrays)
