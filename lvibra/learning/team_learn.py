"""Learning in the arms' Markov game (any number of arms, every learner): train a
learner (:func:`train`), keep it in a policy file (:func:`save_team_policy`) and read it back
(:func:`load_team_policy`, a Chooser for :func:`~lvibra.task.play.run`). The learners: :mod:`lvibra.learning.tabular.team_tabular`.

The file holds ``meta`` (JSON: the format, the learner, what it was learned for and how) and
the learner's arrays (for the tabular learners ``states{j}`` and ``q{j}``: the state index and
Q-table of table j). What it was learned for is a :class:`TeamIdentity`: the cell's name, the
digest of its values (:meth:`SharedCellSpec.digest`, the grid included), the grid, the arms'
names, and the digest of the game itself (every activity's duration and the conflict table), so
a policy is refused on another cell, grid or arm pair, and when a change of lvibra's motion
code changed the game it was learned on (but not for a code change that leaves the game be).

Each learner kind has one trainer and one reader here (:data:`LEARNERS`); a new kind (the
compact learner) adds its entry and the CLI takes it as it is.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from lvibra._version import __version__
from lvibra.cell.shared import MAX_ARMS, SharedCellSpec
from lvibra.errors import LvibraError, ParameterError, PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz
from lvibra.learning.modes import choose
from lvibra.learning.policy import TEAM_FORMAT, policy_kind, read_npz
from lvibra.learning.tabular.team_tabular import TabularLearner, n_tables, train_tabular, view_fields
from lvibra.learning.team_learner import LearnerKind, TeamConfig, TeamLearner, game_digest
from lvibra.task.game import Team


@dataclass(frozen=True)
class TeamIdentity:
    """What a policy of several arms was learned for."""

    cell: str
    """The cell's name (a label: the digests say what it is)."""
    cell_digest: str
    """:meth:`SharedCellSpec.digest` of the cell with its grid."""
    rows: int
    cols: int
    arms: tuple[str, ...]
    """The arms' names, in the cell file's order."""
    game_digest: str
    """:func:`game_digest` of the team it was learned on."""

    @classmethod
    def of(cls, spec: SharedCellSpec, team: Team) -> TeamIdentity:
        """The identity of ``team``, built from ``spec``."""
        return cls(spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, team.names, game_digest(team))


@dataclass(frozen=True)
class TeamPolicyMeta:
    """The metadata of a policy file of several arms."""

    identity: TeamIdentity
    learner: LearnerKind
    n_actions: int
    observation: tuple[str, ...]
    """The names of a tabular learner's observation integers (the columns of ``states{j}``)."""
    episodes: int
    alpha: float
    epsilon: float
    seed: int
    lvibra_version: str
    format: str = TEAM_FORMAT

    def to_dict(self) -> dict[str, Any]:
        """The metadata as one flat JSON object (the identity's keys beside the others)."""
        data = asdict(self)
        data.update(data.pop("identity"))
        return data


class TeamPolicy(NamedTuple):
    """A policy file read back: its metadata and the learner it holds."""

    meta: TeamPolicyMeta
    learner: TeamLearner

    def check_cell(self, spec: SharedCellSpec) -> None:
        """PolicyFileError unless the policy was learned for this cell and grid (before the
        team is built)."""
        m = self.meta.identity
        self._check_grid(spec.grid.rows, spec.grid.cols, spec.arm_names)
        if m.cell_digest != spec.digest():
            raise PolicyFileError(f"the policy was learned for cell {m.cell!r} with other values (digest "
                                  f"{m.cell_digest[:12]}) than cell {spec.name!r} here ({spec.digest()[:12]}); retrain it")

    def check_team(self, team: Team) -> None:
        """PolicyFileError unless the policy was learned on this team's game."""
        m = self.meta.identity
        self._check_grid(team.layout.rows, team.layout.cols, team.names)
        if self.meta.n_actions != team.n_actions:
            raise PolicyFileError(f"the policy chooses among {self.meta.n_actions} actions, this team's arms among "
                                  f"{team.n_actions}; the file is damaged: train the policy again")
        here = game_digest(team)
        if m.game_digest != here:
            raise PolicyFileError(f"the policy was learned on a game with other durations or conflicts (digest "
                                  f"{m.game_digest[:12]}) than this team's ({here[:12]}); retrain it")

    def _check_grid(self, rows: int, cols: int, arms: tuple[str, ...]) -> None:
        m = self.meta.identity
        if len(m.arms) != len(arms):
            raise PolicyFileError(f"the policy is a policy of {len(m.arms)} arms ({', '.join(m.arms)}); this cell has "
                                  f"{len(arms)} ({', '.join(arms)}) and needs a policy of its arms: write one with "
                                  "lvibra train on it")
        if (m.rows, m.cols) != (rows, cols):
            raise PolicyFileError(f"the policy was learned on a {m.rows}x{m.cols} grid, not {rows}x{cols}; train one "
                                  f"for this grid or use it with rows = {m.rows}, cols = {m.cols}")
        if m.arms != tuple(arms):
            raise PolicyFileError(f"the policy was learned for arms {', '.join(m.arms)}, not "
                                  f"{', '.join(arms)}; train one for this cell")


class _Learner(NamedTuple):
    train: Callable[[Team, LearnerKind, TeamConfig, Callable[[int], None] | None, Path | None, bool], TeamLearner]
    """Trains; its last two arguments: the run's checkpoint path (or None) and whether to resume
    from it (only where ``resumes``)."""
    read: Callable[[TeamPolicyMeta, dict[str, np.ndarray]], TeamLearner]
    """Builds the learner from a file's arrays; ValueError says what is wrong with them."""
    resumes: bool = False
    """The trainer checkpoints its run and resumes it."""


def _read_tabular(meta: TeamPolicyMeta, arrays: dict[str, np.ndarray]) -> TabularLearner:
    """The tabular learner of ``arrays``: ``states{j}`` (S, K) integers, unique rows, and
    ``q{j}`` (S, A) finite floats for each table j; ValueError otherwise."""
    width = len(meta.observation)
    for j in range(n_tables(meta.learner, len(meta.identity.arms))):
        states, q = arrays.get(f"states{j}"), arrays.get(f"q{j}")
        if states is None or q is None:
            raise ValueError(f"it has no states{j} and q{j} arrays, which a {meta.learner} policy holds")
        if states.dtype.kind not in "iu" or q.dtype.kind != "f":
            raise ValueError(f"states{j} holds {states.dtype.name} and q{j} {q.dtype.name}, not integers and floats")
        if states.ndim != 2 or states.shape[1] != width or q.shape != (len(states), meta.n_actions):
            raise ValueError(f"states{j} has shape {states.shape} and q{j} {q.shape}, not (S, {width}) and "
                             f"(S, {meta.n_actions})")
        if not np.isfinite(q).all():
            raise ValueError(f"q{j} holds values that are not finite")
        if len(np.unique(states, axis=0)) != len(states):
            raise ValueError(f"states{j} lists a state twice")
    return TabularLearner.from_arrays(meta.learner, meta.n_actions, width, arrays, len(meta.identity.arms))


def _read_neural(meta: TeamPolicyMeta, arrays: dict[str, np.ndarray]) -> TeamLearner:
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
    from lvibra.learning.neural.team_neural import train_team_neural
    from lvibra.learning.neural.team_neural_dqn import TeamNeuralConfig

    report = None if progress is None else (lambda p: progress(p.steps))
    return train_team_neural(team, TeamNeuralConfig(steps=config.episodes, seed=config.seed), report,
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
    meta = TeamPolicyMeta(TeamIdentity.of(spec, team), learner.kind, team.n_actions,
                          observation(learner.kind, team.layout.n_cells, team.names), episodes,
                          alpha, epsilon, config.seed, __version__)
    atomic_write_bytes(path, deterministic_npz({"meta": np.array(json.dumps(meta.to_dict(), sort_keys=True)),
                                                **learner.arrays()}))


def read_team_policy(path: Path | str) -> TeamPolicy:
    """Read a policy file of several arms; PolicyFileError naming the file when it is damaged, of
    another kind, or not a policy."""
    arrays = read_npz(path, "policy file")
    name = repr(str(path))
    if "meta" not in arrays or arrays["meta"].dtype.kind != "U" or arrays["meta"].shape != ():
        raise PolicyFileError(f"policy file {name} is not an lvibra policy (it has no meta text)")
    try:
        data = json.loads(str(arrays["meta"]))
    except ValueError as exc:
        raise PolicyFileError(f"policy file {name} is not an lvibra policy (its meta is not JSON: {exc})") from None
    found = data.get("format") if isinstance(data, dict) else None
    kind, arms = policy_kind(arrays)
    if arms == 1:
        raise PolicyFileError(f"policy file {name} is {kind}; a cell of several arms needs a policy of its arms: "
                              "write one with lvibra train on it")
    if found != TEAM_FORMAT:
        raise PolicyFileError(f"policy file {name} has format {found!r}; expected {TEAM_FORMAT!r}")
    try:
        meta = _meta(data)
        learner = LEARNERS[meta.learner].read(meta, arrays)
    except (TypeError, ValueError, LvibraError) as exc:
        raise PolicyFileError(f"policy file {name} is damaged: {exc}; train the policy again") from None
    return TeamPolicy(meta, learner)


def load_team_policy(path: Path | str, team: Team) -> TeamLearner:
    """The learner of a policy file of several arms, once it is checked to be for ``team``'s game."""
    policy = read_team_policy(path)
    policy.check_team(team)
    return policy.learner


_TEXT, _INT, _LIST, _NUMBER = ((str,), "text"), ((int,), "an integer"), ((list,), "a list"), ((int, float), "a number")
_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "cell": _TEXT, "cell_digest": _TEXT, "rows": _INT, "cols": _INT, "arms": _LIST, "game_digest": _TEXT,
    "learner": _TEXT, "n_actions": _INT, "observation": _LIST, "episodes": _INT, "alpha": _NUMBER,
    "epsilon": _NUMBER, "seed": _INT, "lvibra_version": _TEXT, "format": _TEXT,
}
"""Every metadata key, the JSON types its value may have and their name."""


def _meta(data: dict[str, Any]) -> TeamPolicyMeta:
    """The metadata of ``data``; ValueError naming the first key that is missing, unknown, of
    the wrong type or inconsistent with the others."""
    unknown, missing = sorted(set(data) - set(_TYPES)), sorted(set(_TYPES) - set(data))
    if unknown or missing:
        raise ValueError(f"its metadata {'has unknown ' + ', '.join(unknown) if unknown else 'lacks ' + ', '.join(missing)}")
    for key, (types, word) in _TYPES.items():
        if not isinstance(data[key], types) or isinstance(data[key], bool):
            raise TypeError(f"its metadata {key} = {str(data[key])[:40]!r} is not {word}")
    arms = data["arms"]
    if not 2 <= len(arms) <= MAX_ARMS or not all(isinstance(a, str) for a in arms):
        raise ValueError(f"its metadata arms = {str(arms)[:60]} are not 2 to {MAX_ARMS} arm names")
    if data["learner"] not in [k.value for k in LEARNERS]:
        raise ValueError(f"learner {str(data['learner'])[:40]!r} is unknown; use one of: "
                         f"{', '.join(k.value for k in LEARNERS)}")
    kind = LearnerKind(data["learner"])
    observed = tuple(map(str, data["observation"]))
    if observed != observation(kind, data["rows"] * data["cols"], tuple(arms)):
        raise ValueError(f"its observation {', '.join(observed)[:80]} is not the {kind} learner's on its grid")
    identity = TeamIdentity(data["cell"], data["cell_digest"], data["rows"], data["cols"], tuple(arms),
                            data["game_digest"])
    return TeamPolicyMeta(identity, kind, data["n_actions"], observed, data["episodes"], data["alpha"],
                          data["epsilon"], data["seed"], data["lvibra_version"], data["format"])
