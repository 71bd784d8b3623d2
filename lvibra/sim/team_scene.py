"""TeamScene: what a simulated two-arm cell is made of, built once and shared by every episode:
the two-arm game (motion models, conflict table) and each arm's scene."""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from lvibra.cell.shared import SharedCellSpec
from lvibra.errors import ParameterError
from lvibra.sim.scene import Scene
from lvibra.task.game import Team


@dataclass(frozen=True, eq=False)
class TeamScene:
    """The static two-arm cell: the game (motion models, conflicts) and each arm's scene."""

    spec: SharedCellSpec
    team: Team
    scenes: tuple[Scene, Scene]
    groups: tuple[fcl.DynamicAABBTreeCollisionManager, fcl.DynamicAABBTreeCollisionManager] = field(repr=False)
    """Each arm's moving links as one broadphase group (for the arm-arm distance)."""

    @classmethod
    def build(cls, spec: SharedCellSpec, team: Team) -> TeamScene:
        """The scene of ``spec`` played as ``team`` (built from the same cell and grid)."""
        if (team.layout.rows, team.layout.cols) != (spec.grid.rows, spec.grid.cols):
            raise ParameterError("team", f"is for a {team.layout.rows}x{team.layout.cols} grid, the cell for "
                                         f"{spec.grid.rows}x{spec.grid.cols}")
        scenes = tuple(Scene.build(spec.arm_cell(k), team.models[k]) for k in range(2))
        groups = []
        for scene in scenes:
            group = fcl.DynamicAABBTreeCollisionManager()
            group.registerObjects([s.obj for s in scene.world.moving])
            group.setup()
            groups.append(group)
        return cls(spec, team, (scenes[0], scenes[1]), (groups[0], groups[1]))

    def arm_distance(self, q0: np.ndarray, q1: np.ndarray) -> float:
        """The smallest distance between the two arms' links at ``q0`` and ``q1`` [m]."""
        self.scenes[1].world.place(q1)
        self.groups[1].update()
        return self.scenes[0].world.distance_to_group(q0, self.groups[1])
