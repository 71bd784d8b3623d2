"""RunIdentity: what a training run is for, on a cell of any number of arms. A policy file and
a checkpoint record it, and a policy or checkpoint is only used where the identity matches."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from lvibra.cell.layout import Layout
from lvibra.cell.schema import GRID_SIZE
from lvibra.cell.shared import MAX_ARMS
from lvibra.cell.spec import CellSpec
from lvibra.errors import ParameterError, PolicyFileError
from lvibra.learning.modes import Reward, ShapingName, choose

if TYPE_CHECKING:
    from lvibra.cell.shared import SharedCellSpec
    from lvibra.task.game import Team

KEYS = ("cell", "cell_digest", "rows", "cols", "reward", "shaping")
"""The keys of a one-arm identity's dict (:meth:`RunIdentity.to_dict`)."""
ARMS_KEYS = ("cell", "cell_digest", "rows", "cols", "arms", "game_digest")
"""The keys of the identity's dict on a cell of several arms (whose game has the time reward)."""
_DIGEST = re.compile(r"[0-9a-f]{64}")


def is_int(value: Any) -> bool:
    """True for an int (not a bool, which JSON and Python also count as one)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """True for an int or a finite float (not a bool; an int of any size, which JSON allows and
    a float conversion would overflow)."""
    return not isinstance(value, bool) and (isinstance(value, int) or (isinstance(value, float) and math.isfinite(value)))


@dataclass(frozen=True)
class RunIdentity:
    """The cell (its name and the digest of its values), the grid, the reward and its shaping;
    on a cell of several arms also the arms' names and the digest of their game."""

    cell: str
    """The cell's name (a label: the digests say what the cell is)."""
    cell_digest: str
    """Digest of the cell file's values that decide motions and policies (CellSpec.digest, or
    SharedCellSpec.digest with its grid)."""
    rows: int
    cols: int
    reward: Reward = Reward.TIME
    shaping: ShapingName | str = ""
    """The shaping of the paper reward; "" for the time reward."""
    arms: tuple[str, ...] = ()
    """The arms' names in the cell file's order; () on a one-arm cell."""
    game_digest: str = ""
    """Several arms: :func:`lvibra.task.game.game_digest` of their game (every activity's
    duration and every pair's conflicts); "" while the game is not built yet."""

    DECIDING = ("cell_digest", "rows", "cols", "reward", "shaping")
    """The fields two one-arm runs must share for a policy or checkpoint of one to serve the other."""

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
        for name in ("cell_digest", "game_digest"):
            value = getattr(self, name)
            if not isinstance(value, str) or not (_DIGEST.fullmatch(value) or (name == "game_digest" and not value)):
                raise ParameterError(name, f"= {value!r} is not a SHA-256 digest (64 hex digits)")
        low, high = GRID_SIZE
        for name in ("rows", "cols"):
            value = getattr(self, name)
            if not is_int(value) or not low <= value <= high:
                raise ParameterError(name, f"= {value!r} must be an integer in [{low}, {high}]")
        arms = self.arms
        if not isinstance(arms, tuple | list) or not all(isinstance(a, str) for a in arms) or len(arms) == 1 \
                or len(arms) > MAX_ARMS:
            raise ParameterError("arms", f"= {str(arms)[:60]} are not 2 to {MAX_ARMS} arm names (or none, for one arm)")
        object.__setattr__(self, "arms", tuple(arms))
        if arms and reward is not Reward.TIME:
            raise ParameterError("reward", f"= {reward.value!r}: the game of several arms has the time reward")

    @classmethod
    def of(cls, spec: CellSpec, reward: Reward | str, shaping: ShapingName | str = ShapingName.TABLE1) -> RunIdentity:
        """The identity of a run on the one-arm cell ``spec`` (its grid) with ``reward`` (and the
        paper reward's ``shaping``)."""
        return cls(spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, choose(Reward, reward, "reward"), shaping)

    @classmethod
    def of_game(cls, spec: SharedCellSpec, team: Team | None = None) -> RunIdentity:
        """The identity of a run on the cell of several arms ``spec`` and its game ``team``
        (without it, the identity of the cell alone: a check against it leaves out the game)."""
        from lvibra.task.game import game_digest

        digest = "" if team is None else game_digest(team)
        return cls(spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, Reward.TIME, "", spec.arm_names, digest)

    @property
    def layout(self) -> Layout:
        """The encoding of the run's states and actions."""
        return Layout(self.rows, self.cols, stations=self.reward is Reward.TIME)

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys of :meth:`to_dict`: :data:`KEYS` on one arm, :data:`ARMS_KEYS` on several."""
        return ARMS_KEYS if self.arms else KEYS

    def to_dict(self) -> dict[str, Any]:
        """The identity as JSON-ready values (the keys a policy file's metadata uses)."""
        values = {"cell": self.cell, "cell_digest": self.cell_digest, "rows": self.rows, "cols": self.cols,
                  "reward": self.reward.value, "shaping": str(self.shaping), "arms": list(self.arms),
                  "game_digest": self.game_digest}
        return {key: values[key] for key in self.keys}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunIdentity:
        """Inverse of :meth:`to_dict` (the keys of several arms where ``data`` has ``arms``):
        ValueError for a missing key, ParameterError for a value of the wrong type or out of its
        range (both name the key)."""
        keys = ARMS_KEYS if "arms" in data else KEYS
        missing = [key for key in keys if key not in data]
        if missing:
            raise ValueError(f"no {', '.join(missing)} recorded")
        if "arms" in data and not isinstance(data["arms"], list):
            raise ParameterError("arms", f"= {str(data['arms'])[:60]} is not a list of arm names")
        return cls(**{key: data[key] for key in keys})

    def differences(self, recorded: dict[str, Any]) -> list[tuple[str, Any, Any]]:
        """(field, recorded value, this run's value) of every deciding field where the
        ``recorded`` identity (a :meth:`to_dict`, perhaps without ``cell``) differs."""
        mine = self.to_dict()
        return [(key, recorded.get(key), mine[key]) for key in self.DECIDING if recorded.get(key) != mine[key]]

    def check(self, here: RunIdentity) -> None:
        """PolicyFileError, one line, unless a policy learned for this identity serves the run of
        identity ``here`` (its arms, grid, reward, cell values and, where ``here`` knows it, game)."""
        m = self
        if len(m.arms) != len(here.arms) and m.arms and here.arms:
            raise PolicyFileError(f"the policy is a policy of {len(m.arms)} arms ({', '.join(m.arms)}); this cell has "
                                  f"{len(here.arms)} ({', '.join(here.arms)}) and needs a policy of its arms: write one "
                                  "with lvibra train on it")
        if (m.rows, m.cols) != (here.rows, here.cols):
            raise PolicyFileError(f"the policy was learned on a {m.rows}x{m.cols} grid, not {here.rows}x{here.cols}; "
                                  f"train one for this grid or use it with rows = {m.rows}, cols = {m.cols}")
        if m.arms != here.arms:
            raise PolicyFileError(f"the policy was learned for arms {', '.join(m.arms) or 'one arm'}, not "
                                  f"{', '.join(here.arms) or 'one arm'}; train one for this cell")
        if m.reward != here.reward:
            raise PolicyFileError(f"the policy was learned with the {m.reward.value!r} reward, not {here.reward.value!r}")
        if m.cell_digest != here.cell_digest:
            raise PolicyFileError(f"the policy was learned for cell {m.cell!r} with other values (digest "
                                  f"{m.cell_digest[:12]}) than cell {here.cell!r} here ({here.cell_digest[:12]}); retrain it")
        if m.shaping != here.shaping:
            raise PolicyFileError(f"the policy was learned with the {m.shaping!r} shaping, not {here.shaping!r}")
        if here.game_digest and m.game_digest != here.game_digest:
            raise PolicyFileError(f"the policy was learned on a game with other durations or conflicts (digest "
                                  f"{m.game_digest[:12]}) than this team's ({here.game_digest[:12]}); retrain it")
