"""Policy files: a learned Q-table and its greedy actions in one npz, with JSON metadata.

The file records what it was learned for (the cell file's digest, the grid, the reward mode)
and how (gamma, alpha, seed, episodes); loading it for another cell or grid is an error. It is
written byte for byte the same for the same training run: the zip entries carry a fixed date.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz, read_npz as _read_npz

FORMAT = "lvibra-policy-1"


@dataclass(frozen=True)
class PolicyMeta:
    """What a policy was learned for and how."""

    cell: str
    cell_digest: str
    rows: int
    cols: int
    reward: str
    shaping: str
    gamma: float
    alpha: float
    seed: int
    episodes: int
    envs: int
    lvibra_version: str
    n_states: int
    n_actions: int
    format: str = FORMAT


@dataclass(frozen=True)
class Policy:
    """A greedy policy over an MDP's states, with the Q-values it came from."""

    meta: PolicyMeta
    greedy: np.ndarray
    """(S,) action of each state."""
    q: np.ndarray
    """(S, A) learned Q-values (float32)."""

    def check_matches(self, cell: str, cell_digest: str, rows: int, cols: int, reward: str) -> None:
        """Raise PolicyFileError unless this policy was learned for that cell, grid and reward."""
        m = self.meta
        if (m.rows, m.cols) != (rows, cols):
            raise PolicyFileError(
                f"the policy was learned on a {m.rows}x{m.cols} grid, not {rows}x{cols}; train "
                f"one for this grid or pass --rows {m.rows} --cols {m.cols}"
            )
        if m.reward != reward:
            raise PolicyFileError(f"the policy was learned with the {m.reward!r} reward, not {reward!r}")
        if m.cell_digest != cell_digest:
            raise PolicyFileError(
                f"the policy was learned for cell {m.cell!r} with other values (digest "
                f"{m.cell_digest[:12]}) than cell {cell!r} here ({cell_digest[:12]}); retrain it"
            )


def save_policy(path: Path | str, policy: Policy) -> None:
    """Write ``policy`` to ``path`` atomically."""
    atomic_write_bytes(path, deterministic_npz({
        "meta": np.array(json.dumps(asdict(policy.meta), sort_keys=True)),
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
        meta = PolicyMeta(**json.loads(str(arrays["meta"])))
        greedy = arrays["greedy"].astype(np.int64)
        q = arrays["q"]
    except (KeyError, TypeError, ValueError) as exc:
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
