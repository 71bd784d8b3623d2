"""RunIdentity: what a training run is for. A policy file and a checkpoint record it, and a
policy or checkpoint is only used where the identity matches."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lvibra.cell.layout import Layout
from lvibra.cell.spec import CellSpec
from lvibra.learning.modes import Reward, ShapingName, choose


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
        reward = choose(Reward, self.reward, "reward")
        object.__setattr__(self, "reward", reward)
        shaping = "" if reward is Reward.TIME else choose(ShapingName, self.shaping, "shaping")
        object.__setattr__(self, "shaping", shaping)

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
        """Inverse of :meth:`to_dict` (KeyError for a missing key)."""
        return cls(data["cell"], data["cell_digest"], data["rows"], data["cols"], data["reward"], data["shaping"])

    def differences(self, recorded: dict[str, Any]) -> list[tuple[str, Any, Any]]:
        """(field, recorded value, this run's value) of every deciding field where the
        ``recorded`` identity (a :meth:`to_dict`, perhaps without ``cell``) differs."""
        mine = self.to_dict()
        return [(key, recorded.get(key), mine[key]) for key in self.DECIDING if recorded.get(key) != mine[key]]
