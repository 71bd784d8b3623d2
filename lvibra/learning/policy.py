"""Policy files: a learned Q-table and its greedy actions in one npz, with JSON metadata.

The file records what it was learned for (:class:`RunIdentity`: the cell file's digest, the
grid, the reward) and how (gamma, alpha, seed, episodes); using it for another cell or grid is
an error. It is written byte for byte the same for the same training run: the zip entries
carry a fixed date. A loaded :class:`Policy` is a controller: ``policy.act(location, table)``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz
from lvibra.io import read_npz as _read_npz
from lvibra.learning.identity import RunIdentity

FORMAT = "lvibra-policy-1"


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

    def to_dict(self) -> dict[str, Any]:
        """The metadata as one flat JSON object (the identity's keys beside the others)."""
        data = asdict(self)
        data.update(self.identity.to_dict())
        del data["identity"]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyMeta:
        """Inverse of :meth:`to_dict` (KeyError or TypeError when a key is missing or unknown)."""
        rest = {k: v for k, v in data.items() if k not in RunIdentity.DECIDING and k != "cell"}
        return cls(RunIdentity.from_dict(data), **rest)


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
    try:
        return _read_npz(path)
    except FileNotFoundError:
        raise PolicyFileError(f"{what} {str(path)!r} does not exist") from None
    except ValueError as exc:
        raise PolicyFileError(f"{what} {str(path)!r} is damaged or not an lvibra npz file ({exc})") from None


def load_policy(path: Path | str) -> Policy:
    """Read a policy file; PolicyFileError when it is damaged or not a policy."""
    arrays = read_npz(path, "policy file")
    try:
        meta = PolicyMeta.from_dict(json.loads(str(arrays["meta"])))
        greedy = arrays["greedy"].astype(np.int64)
        q = arrays["q"]
    except (KeyError, TypeError, ValueError, LvibraError) as exc:
        raise PolicyFileError(f"policy file {str(path)!r} is not an lvibra policy ({exc})") from None
    if meta.format != FORMAT:
        raise PolicyFileError(f"policy file {str(path)!r} has format {meta.format!r}; expected {FORMAT!r}")
    if greedy.shape != (meta.n_states,) or q.shape != (meta.n_states, meta.n_actions):
        raise PolicyFileError(
            f"policy file {str(path)!r} is damaged: tables of shape {greedy.shape} and {q.shape}, "
            f"metadata says {meta.n_states} states x {meta.n_actions} actions"
        )
    if np.any((greedy < 0) | (greedy >= meta.n_actions)):
        raise PolicyFileError(f"policy file {str(path)!r} is damaged: actions outside [0, {meta.n_actions})")
    return Policy(meta, greedy, q)

