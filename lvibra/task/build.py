"""The team of a cell file: each arm's motion model and the conflict table of every pair of
arms, built or read from the motion-model cache."""

from __future__ import annotations

from itertools import combinations

from lvibra.cell.shared import SharedCellSpec, blame_arm
from lvibra.cell.spec import CellSpec
from lvibra.errors import CellSpecError, LvibraError, ParameterError
from lvibra.task.game import Team

SINGLE_ARM_NAME = "arm0"
"""The name of the one arm of a single-arm cell, as a team of one."""


def build_team(spec: SharedCellSpec | CellSpec, cache: bool = True) -> Team:
    """The game of a cell: each arm's motion model (as a single-arm cell, built or read from
    the cache) and the conflict table of every pair (likewise). A single-arm cell is a team of
    one (no pairs)."""
    from lvibra.motion.build import build_motion_model
    from lvibra.motion.conflicts import build_conflicts

    if isinstance(spec, CellSpec):
        return Team.of((SINGLE_ARM_NAME,), (build_motion_model(spec, cache=cache),), ())
    if not isinstance(spec, SharedCellSpec):
        raise ParameterError("spec", "must be a SharedCellSpec (lvibra.load_shared_cell(...)) or a CellSpec, "
                                     f"not {type(spec).__name__}")
    cells, names = spec.arm_cells, spec.arm_names
    models = []
    for k, cell in enumerate(cells):
        try:
            models.append(build_motion_model(cell, cache=cache))
        except CellSpecError as exc:
            raise blame_arm(exc, k) from None
        except LvibraError as exc:
            raise LvibraError(f"arm {spec.arms[k].name} (arms[{k}]): {exc}") from None
    pairs = tuple(build_conflicts((cells[i], cells[j]), (models[i], models[j]), (names[i], names[j]), cache=cache)
                  for i, j in combinations(range(len(cells)), 2))
    return Team.of(tuple(names), tuple(models), pairs)
