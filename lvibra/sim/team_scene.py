"""TeamScene: what a simulated cell of several arms is made of, built once and shared by every
episode: the game (motion models, conflict tables) and each arm's scene."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import fcl
import numpy as np

from lvibra.cell.shared import SharedCellSpec
from lvibra.errors import ParameterError
from lvibra.sim.scene import Scene
from lvibra.task.game import Team


@dataclass(frozen=True, eq=False)
class TeamScene:
    """The static cell of several arms: the game (motion models, conflicts) and each arm's scene."""

    spec: SharedCellSpec
    team: Team
    scenes: tuple[Scene, ...]
    groups: tuple[fcl.DynamicAABBTreeCollisionManager, ...] = field(repr=False)
    """Each arm's moving links as one broadphase group (for the arm-arm distance)."""

    @classmethod
    def build(cls, spec: SharedCellSpec, team: Team) -> TeamScene:
        """The scene of ``spec`` played as ``team`` (built from the same cell and grid)."""
        if (team.layout.rows, team.layout.cols) != (spec.grid.rows, spec.grid.cols):
            raise ParameterError("team", f"is for a {team.layout.rows}x{team.layout.cols} grid, the cell for "
                                         f"{spec.grid.rows}x{spec.grid.cols}")
        scenes = tuple(Scene.build(spec.arm_cell(k), team.models[k]) for k in range(team.n_arms))
        groups = []
        for scene in scenes:
            group = fcl.DynamicAABBTreeCollisionManager()
            group.registerObjects([s.obj for s in scene.world.moving])
            group.setup()
            groups.append(group)
        return cls(spec, team, scenes, tuple(groups))

    def arm_distance(self, qs: Sequence[np.ndarray]) -> float:
        """The smallest distance between the links of any two arms, each at its configuration
        in ``qs`` [m]."""
        best = math.inf
        for j in range(1, len(qs)):
            self.scenes[j].world.place(qs[j])
            self.groups[j].update()
            for i in range(j):
                best = min(best, self.scenes[i].world.distance_to_group(qs[i], self.groups[j]))
        return best
