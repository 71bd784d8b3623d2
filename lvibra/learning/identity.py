"""RunIdentity: what a training run is for. A policy file and a checkpoint record it, and a
policy or checkpoint is only used where the identity matches."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from lvibra.cell.layout import Layout
from lvibra.cell.schema import GRID_SIZE
from lvibra.cell.spec import CellSpec
from lvibra.errors import ParameterError
from lvibra.learning.modes import Reward, ShapingName, choose

KEYS = ("cell", "cell_digest", "rows", "cols", "reward", "shaping")
"""The keys of an identity's dict (:meth:`RunIdentity.to_dict`)."""
_DIGEST = re.compile(r"[0-9a-f]{64}")


def is_int(value: Any) -> bool:
    """True for an int (not a bool, which JSON and Python also count as one)."""
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class RunIdentity:
    """The cell (its name and the digest of its values), the grid, the reward and its shaping."""

    cell: str
    """The cell's name (a label: the digest says what the cell is)."""
    cell_digest: str
    """Digest of the cell file's values that decide motions and policies (CellSpec.digest)."""
    rows: int
    cols: int
    reward: Reward
    shaping: ShapingName | str = ""
    """The shaping of the paper reward; "" for the time reward."""

    DECIDING = ("cell_digest", "rows", "cols", "reward", "shaping")
    """The fields two runs must share for a policy or checkpoint of one to serve the other."""

    def __post_init__(self) -> None:
        if not isinstance(self.reward, str):
            raise ParameterError("reward", f"= {self.reward!r} is not a reward; use one of: time, paper")
        reward = choose(Reward, self.reward, "reward")
        object.__setattr__(self, "reward", reward)
        if not isinstance(self.shaping, str):
            raise ParameterError("shaping", f"= {self.shaping!r} is not a shaping name")
        shaping = "" if reward is Reward.TIME else choose(ShapingName, self.shaping, "shaping")
        object.__setattr__(self, "shaping", shaping)
        if not isinstance(self.cell, str):
            raise ParameterError("cell", f"= {self.cell!r} is not a cell name")
        if not isinstance(self.cell_digest, str) or not _DIGEST.fullmatch(self.cell_digest):
            raise ParameterError("cell_digest", f"= {self.cell_digest!r} is not a SHA-256 digest (64 hex digits)")
        low, high = GRID_SIZE
        for name in ("rows", "cols"):
            value = getattr(self, name)
            if not is_int(value) or not low <= value <= high:
                raise ParameterError(name, f"= {value!r} must be an integer in [{low}, {high}]")

    @classmethod
    def of(cls, spec: CellSpec, reward: Reward | str, shaping: ShapingName | str = ShapingName.TABLE1) -> RunIdentity:
        """The identity of a run on cell ``spec`` (its grid) with ``reward`` (and the paper
        reward's ``shaping``)."""
        return cls(spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, choose(Reward, reward, "reward"), shaping)

    @property
    def layout(self) -> Layout:
        """The encoding of the run's states and actions."""
        return Layout(self.rows, self.cols, stations=self.reward is Reward.TIME)

    def to_dict(self) -> dict[str, Any]:
        """The identity as JSON-ready values (the keys a policy file's metadata uses)."""
        return {"cell": self.cell, "cell_digest": self.cell_digest, "rows": self.rows, "cols": self.cols,
                "reward": self.reward.value, "shaping": str(self.shaping)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunIdentity:
        """Inverse of :meth:`to_dict`: ValueError for a missing key, ParameterError for a value of
        the wrong type or out of its range (both name the key)."""
        missing = [key for key in KEYS if key not in data]
        if missing:
            raise ValueError(f"no {', '.join(missing)} recorded")
        return cls(*(data[key] for key in KEYS))

    def differences(self, recorded: dict[str, Any]) -> list[tuple[str, Any, Any]]:
        """(field, recorded value, this run's value) of every deciding field where the
        ``recorded`` identity (a :meth:`to_dict`, perhaps without ``cell``) differs."""
        mine = self.to_dict()
        return [(key, recorded.get(key), mine[key]) for key in self.DECIDING if recorded.get(key) != mine[key]]
