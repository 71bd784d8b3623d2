"""Policy files: a learned Q-table and its greedy actions in one npz, with JSON metadata.

The file records what it was learned for (:class:`RunIdentity`: the cell file's digest, the
grid, the reward) and how (gamma, alpha, seed, episodes); using it for another cell or grid is
an error. It is written byte for byte the same for the same training run: the zip entries
carry a fixed date. A loaded :class:`Policy` is a controller: ``policy.act(location, table)``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, ParameterError, PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz
from lvibra.io import read_npz as _read_npz
from lvibra.learning.identity import KEYS, RunIdentity, is_int
from lvibra.learning.tabular.state import q_table_problem

FORMAT = "lvibra-policy-1"
NEURAL_FORMAT = "lvibra-neural-policy-1"
"""The format of a neural policy file (lvibra.learning.neural.neural_policy), named here so that a
reader can tell the kinds apart without importing JAX."""
TEAM_FORMAT = "lvibra-team-policy-1"
"""The format of a policy file of several arms (lvibra.learning.team_learn), any learner."""
_ARM_WORDS = {1: "one", 2: "two", 3: "three", 4: "four"}


def _meta_dict(arrays: dict[str, Any]) -> dict[str, Any] | None:
    """A policy file's metadata (its ``meta`` array as a JSON object), None without one."""
    try:
        meta = json.loads(str(arrays["meta"]))
    except (KeyError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def policy_format(arrays: dict[str, Any]) -> str:
    """The format a policy file's metadata names (:data:`FORMAT` when it names none, as the
    first one-arm files did; "" without metadata)."""
    meta = _meta_dict(arrays)
    return "" if meta is None else str(meta.get("format", FORMAT))


def policy_kind(arrays: dict[str, Any]) -> tuple[str, int]:
    """What a policy file's arrays hold, from its metadata alone: (``"a one-arm tabular
    policy"``, ``"a one-arm neural policy"``, ``"a three-arm policy (central learner)"``, or
    ``"not an lvibra policy"``) and its number of arms (0 when it is none of these)."""
    meta = _meta_dict(arrays)
    if meta is None:
        return "not an lvibra policy", 0
    found = meta.get("format", FORMAT)
    if found == FORMAT:
        return "a one-arm tabular policy", 1
    if found == NEURAL_FORMAT:
        return "a one-arm neural policy", 1
    arms = meta.get("arms")
    if found == TEAM_FORMAT and isinstance(arms, list) and arms:
        count = _ARM_WORDS.get(len(arms), str(len(arms)))
        return f"a {count}-arm policy ({str(meta.get('learner', '?'))[:20]} learner)", len(arms)
    return f"not an lvibra policy (its format is {str(found)[:40]!r})", 0


def require_arms(path: Path | str, arrays: dict[str, Any], arms: int) -> None:
    """PolicyFileError naming the kind the file holds unless it is a policy of ``arms`` arms
    (any kind of one arm, for ``arms`` = 1); a file that is not a policy at all is left to the
    reader of the kind wanted, which says what is missing."""
    kind, found = policy_kind(arrays)
    if found and found != arms:
        need = "a one-arm policy" if arms == 1 else f"a policy of its {_ARM_WORDS.get(arms, arms)} arms"
        raise PolicyFileError(f"policy file {str(path)!r} is {kind}; this cell has {_ARM_WORDS.get(arms, arms)} "
                              f"arm{'s' if arms > 1 else ''} and needs {need}: write one with lvibra train on it")


def _fraction(value: Any) -> bool:
    """True for an int or float (not a bool) in [0, 1]."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and 0 <= value <= 1


@dataclass(frozen=True)
class PolicyMeta:
    """What a policy was learned for (its identity) and how."""

    identity: RunIdentity
    gamma: float
    alpha: float
    seed: int
    episodes: int
    envs: int
    lvibra_version: str
    n_states: int
    n_actions: int
    format: str = FORMAT

    def __post_init__(self) -> None:
        layout, grid = self.identity.layout, f"{self.identity.rows}x{self.identity.cols}"
        checks = (
            ("gamma", _fraction(self.gamma), "must be a number in [0, 1]"),
            ("alpha", _fraction(self.alpha), "must be a number in [0, 1]"),
            ("seed", is_int(self.seed) and self.seed >= 0, "must be an integer >= 0"),
            ("episodes", is_int(self.episodes) and self.episodes >= 1, "must be an integer >= 1"),
            ("envs", is_int(self.envs) and self.envs >= 1, "must be an integer >= 1"),
            ("lvibra_version", isinstance(self.lvibra_version, str), "must be a version string"),
            ("format", isinstance(self.format, str), "must be a format name"),
            ("n_states", is_int(self.n_states) and self.n_states == layout.n_states,
             f"must be {layout.n_states}, the states of the {grid} grid's MDP"),
            ("n_actions", is_int(self.n_actions) and self.n_actions == layout.n_actions,
             f"must be {layout.n_actions}, the actions of the {grid} grid"),
        )
        for name, ok, bound in checks:
            if not ok:
                raise ParameterError(name, f"= {getattr(self, name)!r} {bound}")

    def to_dict(self) -> dict[str, Any]:
        """The metadata as one flat JSON object (the identity's keys beside the others)."""
        data = asdict(self)
        data.update(self.identity.to_dict())
        del data["identity"]
        return data

    @classmethod
    def from_dict(cls, data: Any) -> PolicyMeta:
        """Inverse of :meth:`to_dict`: TypeError when ``data`` is not a dict, ValueError when a key
        is missing or unknown, ParameterError for a value of the wrong type or out of its range."""
        if not isinstance(data, dict):
            raise TypeError(f"the metadata is a JSON {type(data).__name__}, not an object")
        fields = {f.name for f in dataclasses.fields(cls)} - {"identity"}
        unknown = sorted(set(data) - fields - set(KEYS))
        if unknown:
            raise ValueError(f"unknown metadata {', '.join(map(str, unknown))}")
        missing = sorted(fields - {"format"} - set(data))
        if missing:
            raise ValueError(f"no {', '.join(missing)} recorded")
        return cls(RunIdentity.from_dict(data), **{k: v for k, v in data.items() if k in fields})


@dataclass(frozen=True, eq=False)
class Policy:
    """A greedy policy over an MDP's states, with the Q-values it came from.

    It is a controller: ``policy(location, table)`` or ``policy.act(location, table)`` gives
    the action of the state, in the encoding of :attr:`layout`.
    """

    meta: PolicyMeta
    greedy: np.ndarray = field(repr=False)
    """(S,) action of each state."""
    q: np.ndarray = field(repr=False)
    """(S, A) learned Q-values (float32)."""

    @property
    def layout(self) -> Layout:
        """The encoding of the states and actions the policy was learned over."""
        return self.meta.identity.layout

    def check_matches(self, identity: RunIdentity) -> None:
        """Raise PolicyFileError unless this policy was learned for that cell, grid, reward
        and shaping."""
        m = self.meta.identity
        if (m.rows, m.cols) != (identity.rows, identity.cols):
            raise PolicyFileError(
                f"the policy was learned on a {m.rows}x{m.cols} grid, not {identity.rows}x{identity.cols}; "
                f"train one for this grid or use it with rows = {m.rows}, cols = {m.cols}"
            )
        if m.reward != identity.reward:
            raise PolicyFileError(f"the policy was learned with the {m.reward.value!r} reward, not {identity.reward.value!r}")
        if m.cell_digest != identity.cell_digest:
            raise PolicyFileError(
                f"the policy was learned for cell {m.cell!r} with other values (digest "
                f"{m.cell_digest[:12]}) than cell {identity.cell!r} here ({identity.cell_digest[:12]}); retrain it"
            )
        if m.shaping != identity.shaping:
            raise PolicyFileError(f"the policy was learned with the {m.shaping!r} shaping, not {identity.shaping!r}")

    def act(self, location: int, table: TableState) -> int:
        """The policy's action with the arm at ``location`` over ``table``."""
        return int(self.greedy[self.layout.state(location, table.encode())])

    __call__ = act


def save_policy(path: Path | str, policy: Policy) -> None:
    """Write ``policy`` to ``path`` atomically."""
    atomic_write_bytes(path, deterministic_npz({
        "meta": np.array(json.dumps(policy.meta.to_dict(), sort_keys=True)),
        "greedy": policy.greedy.astype(np.int8),
        "q": policy.q.astype(np.float32),
    }))


def read_npz(path: Path | str, what: str) -> dict[str, Any]:
    """All arrays of an npz file; PolicyFileError naming ``what`` when it cannot be read."""
    if not isinstance(path, str | Path):
        raise PolicyFileError(f"a {what} is given by its path (a str or Path), not {type(path).__name__}")
    try:
        return _read_npz(path)
    except FileNotFoundError:
        raise PolicyFileError(f"{what} {str(path)!r} does not exist") from None
    except ValueError as exc:
        raise PolicyFileError(f"{what} {str(path)!r} is damaged or not an lvibra npz file ({exc})") from None


def _valid_actions(layout: Layout) -> np.ndarray:
    """(S, A) the actions that do something in each state of the layout's full MDP."""
    return np.repeat(layout.valid_masks(), layout.n_configs, axis=0)


def _check_tables(path: Path | str, meta: PolicyMeta, greedy: np.ndarray, q: np.ndarray) -> None:
    """PolicyFileError unless greedy (S,) holds valid actions and q (S, A) floats, finite on the
    valid actions and -inf on the others."""
    def damaged(what: str) -> PolicyFileError:
        return PolicyFileError(f"policy file {str(path)!r} is damaged: {what}; train the policy again")

    if greedy.dtype.kind not in "iu" or q.dtype.kind != "f":
        raise damaged(f"greedy holds {greedy.dtype.name} and q {q.dtype.name}, not integers and floats")
    if greedy.shape != (meta.n_states,) or q.shape != (meta.n_states, meta.n_actions):
        raise damaged(f"tables of shape {greedy.shape} and {q.shape}, metadata says {meta.n_states} states x "
                      f"{meta.n_actions} actions")
    if np.any((greedy < 0) | (greedy >= meta.n_actions)):
        raise damaged(f"actions outside [0, {meta.n_actions})")
    valid = _valid_actions(meta.identity.layout)
    problem = q_table_problem(q, valid)
    if problem:
        raise damaged(problem)
    if not np.all(valid[np.arange(meta.n_states), greedy]):
        raise damaged("greedy picks an action that does nothing (an invalid one) in some state")


def load_policy(path: Path | str) -> Policy:
    """Read a policy file; PolicyFileError when it is damaged or not a policy."""
    return policy_of(read_npz(path, "policy file"), path)


def policy_of(arrays: dict[str, Any], path: Path | str) -> Policy:
    """The policy held by the arrays of the npz at ``path`` (PolicyFileError naming it)."""
    missing = [name for name in ("meta", "greedy", "q") if name not in arrays]
    if missing:
        raise PolicyFileError(f"policy file {str(path)!r} is not an lvibra policy (it has no {', '.join(missing)})")
    try:
        data = json.loads(str(arrays["meta"]))
    except ValueError as exc:
        raise PolicyFileError(f"policy file {str(path)!r} is not an lvibra policy (its meta is not JSON: {exc})") from None
    if isinstance(data, dict) and data.get("format", FORMAT) != FORMAT:
        raise PolicyFileError(f"policy file {str(path)!r} has format {data['format']!r}; expected {FORMAT!r}")
    try:
        meta = PolicyMeta.from_dict(data)
    except (TypeError, ValueError, LvibraError) as exc:
        raise PolicyFileError(f"policy file {str(path)!r} is not an lvibra policy ({exc})") from None
    greedy, q = arrays["greedy"], arrays["q"]
    _check_tables(path, meta, greedy, q)
    return Policy(meta, greedy.astype(np.int64), q)
