"""A policy as a policy file holds it (:class:`Policy`: its metadata and its learner), read back
from a file of any kind that has one, and written: the one-arm Q-table (:class:`QTable`) and the
learners of several arms (:mod:`lvibra.learning.team_learn`). The formats, the kind a file
holds and the metadata are :mod:`lvibra.learning.policy_file`; a one-arm neural policy is
:mod:`lvibra.learning.neural.neural_policy`.

Using a policy for another cell, grid, reward or game is an error, and so is a file of the
wrong kind: "a three-arm policy (central learner); this cell has one arm and needs a one-arm
policy". A loaded one-arm policy's learner is a controller: ``policy.learner(location, table)``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, PolicyFileError
from lvibra.learning.identity import RunIdentity
from lvibra.learning.policy_file import (
    FORMAT,
    NEURAL_FORMAT,
    RECORDS,
    TEAM_FORMAT,
    PolicyMeta,
    read_npz,
    require_arms,
    write_policy_file,
)
from lvibra.learning.tabular.state import q_table_problem
from lvibra.learning.team_learn import read_learner

if TYPE_CHECKING:
    from lvibra.cell.shared import SharedCellSpec
    from lvibra.learning.team_learner import TeamLearner
    from lvibra.task.game import Team


class Stored(Protocol):
    """What a policy file keeps of a learner."""

    def arrays(self) -> dict[str, np.ndarray]:
        """The learner as named arrays."""


@dataclass(frozen=True, eq=False)
class QTable:
    """The one-arm tabular learner: the greedy action of each state of the MDP, with the
    Q-values it came from. It is a controller: ``table(location, cells)`` or
    ``table.act(location, cells)`` gives the action of the state, in the encoding of :attr:`layout`."""

    layout: Layout
    """The encoding of the states and actions it was learned over."""
    greedy: np.ndarray = field(repr=False)
    """(S,) action of each state."""
    q: np.ndarray = field(repr=False)
    """(S, A) learned Q-values (float32)."""

    def act(self, location: int, table: TableState) -> int:
        """The action with the arm at ``location`` over ``table``."""
        return int(self.greedy[self.layout.state(location, table.encode())])

    __call__ = act

    def arrays(self) -> dict[str, np.ndarray]:
        """``greedy`` (int8) and ``q`` (float32)."""
        return {"greedy": self.greedy.astype(np.int8), "q": self.q.astype(np.float32)}


@dataclass(frozen=True, eq=False)
class Policy:
    """A policy and its metadata, as a policy file holds it: a :class:`QTable` on one arm, a
    :class:`~lvibra.learning.team_learner.TeamLearner` on several."""

    meta: PolicyMeta
    learner: Any = field(repr=False)

    def check(self, here: RunIdentity) -> None:
        """PolicyFileError unless the policy was learned for the run of identity ``here``."""
        self.meta.identity.check(here)


def save_policy(path: Path | str, policy: Policy) -> None:
    """Write ``policy`` to ``path`` atomically."""
    write_policy_file(path, policy.meta.to_dict(), policy.learner.arrays())


def read_policy(path: Path | str, arms: int | None = None) -> Policy:
    """Read a policy file (a one-arm Q-table, or a policy of several arms); with ``arms``, one of
    that many arms. PolicyFileError naming the file, one line, when it is damaged, of another
    kind, or not a policy."""
    return policy_of(read_npz(path, "policy file"), path, arms)


def load_policy(path: Path | str) -> Policy:
    """Read a one-arm tabular policy file."""
    return read_policy(path, 1)


def policy_of(arrays: dict[str, Any], path: Path | str, arms: int | None = None) -> Policy:
    """The policy held by the arrays of the npz at ``path`` (PolicyFileError naming it)."""
    name = repr(str(path))
    if arms is not None:
        require_arms(path, arrays, arms)
    if "meta" not in arrays or arrays["meta"].shape != ():
        raise PolicyFileError(f"policy file {name} is not an lvibra policy (it has no meta text)")
    try:
        data = json.loads(str(arrays["meta"]))
    except ValueError as exc:
        raise PolicyFileError(f"policy file {name} is not an lvibra policy (its meta is not JSON: {exc})") from None
    found = data.get("format", FORMAT) if isinstance(data, dict) else FORMAT
    if found == NEURAL_FORMAT:
        raise PolicyFileError(f"policy file {name} is a one-arm neural policy: read it with lvibra.learning.neural."
                              "neural_policy.load_neural_policy (plan_table and controller_for take either one-arm kind)")
    if found not in RECORDS:
        expected = " or ".join(repr(f) for f in RECORDS) if arms is None else repr(FORMAT if arms == 1 else TEAM_FORMAT)
        raise PolicyFileError(f"policy file {name} has format {found!r}; expected {expected}")
    if found == FORMAT:
        missing = [key for key in ("greedy", "q") if key not in arrays]
        if missing:
            raise PolicyFileError(f"policy file {name} is not an lvibra policy (it has no {', '.join(missing)})")
    try:
        meta = PolicyMeta.from_dict(data)
    except (TypeError, ValueError, LvibraError) as exc:
        raise PolicyFileError(f"policy file {name} is not an lvibra policy ({exc})") from None
    try:
        learner = _q_table(meta, arrays) if found == FORMAT else read_learner(meta, arrays)
    except (TypeError, ValueError, LvibraError) as exc:
        raise PolicyFileError(f"policy file {name} is damaged: {exc}; train the policy again") from None
    return Policy(meta, learner)


def _q_table(meta: PolicyMeta, arrays: dict[str, Any]) -> QTable:
    """The Q-table of ``arrays``; ValueError unless greedy (S,) holds valid actions and q (S, A)
    floats, finite on the valid actions and -inf on the others."""
    greedy, q = arrays["greedy"], arrays["q"]
    if greedy.dtype.kind not in "iu" or q.dtype.kind != "f":
        raise ValueError(f"greedy holds {greedy.dtype.name} and q {q.dtype.name}, not integers and floats")
    if greedy.shape != (meta.n_states,) or q.shape != (meta.n_states, meta.n_actions):
        raise ValueError(f"tables of shape {greedy.shape} and {q.shape}, metadata says {meta.n_states} states x "
                         f"{meta.n_actions} actions")
    if np.any((greedy < 0) | (greedy >= meta.n_actions)):
        raise ValueError(f"actions outside [0, {meta.n_actions})")
    layout = meta.identity.layout
    valid = np.repeat(layout.valid_masks(), layout.n_configs, axis=0)  # (S, A): what does something in each state
    problem = q_table_problem(q, valid)
    if problem:
        raise ValueError(problem)
    if not np.all(valid[np.arange(meta.n_states), greedy]):
        raise ValueError("greedy picks an action that does nothing (an invalid one) in some state")
    return QTable(layout, greedy.astype(np.int64), q)


def load_team_policy(path: Path | str, spec: SharedCellSpec, team: Team) -> TeamLearner:
    """The learner of a policy file of several arms, once it is checked to be for ``team``'s
    game on cell ``spec``."""
    policy = read_policy(path, len(team.names))
    policy.check(RunIdentity.of_game(spec, team))
    return policy.learner  # type: ignore[no-any-return]
