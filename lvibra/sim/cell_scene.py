"""CellScene: what a simulated cell is made of, built once and shared by every episode: each
arm's scene (robot, collision world, the people's bodies) and, on a cell of several arms, the
game they play (motion models, conflict tables)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import fcl
import numpy as np

from lvibra.cell.shared import SharedCellSpec
from lvibra.cell.spec import CellSpec
from lvibra.errors import ParameterError
from lvibra.motion.model import MotionModel
from lvibra.sim.scene import Scene
from lvibra.task.game import Team

ONE_ARM = ""
"""The name of a one-arm cell's arm: its society's resource is the ``manipulator`` and its
agents are ``assembly``, ``cleaning`` and ``control``, as in the paper."""


@dataclass(frozen=True, eq=False)
class CellScene:
    """The static cell: each arm's scene, in order, and the game of the arms where they play one."""

    spec: CellSpec | SharedCellSpec
    names: tuple[str, ...]
    scenes: tuple[Scene, ...]
    groups: tuple[fcl.DynamicAABBTreeCollisionManager, ...] = field(repr=False)
    """Each arm's moving links as one broadphase group (for the arm-arm distance)."""
    team: Team | None = None
    """The game of the arms (None on a one-arm cell run by the paper's society)."""

    @classmethod
    def of_arm(cls, spec: CellSpec, model: MotionModel) -> CellScene:
        """The scene of the one-arm cell ``spec`` with ``model`` (of the same grid)."""
        return cls(spec, (ONE_ARM,), (Scene.build(spec, model),), ())

    @classmethod
    def of_team(cls, spec: SharedCellSpec, team: Team) -> CellScene:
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
        return cls(spec, team.names, scenes, tuple(groups), team)

    @property
    def models(self) -> tuple[MotionModel, ...]:
        """Each arm's motion model."""
        return tuple(scene.model for scene in self.scenes)

    @property
    def period(self) -> float:
        """The motion period: the simulation's time step [s]."""
        return self.scenes[0].period

    def arm_distance(self, qs: Sequence[np.ndarray]) -> float:
        """The smallest distance between the links of any two arms, each at its configuration
        in ``qs`` [m] (inf with one arm)."""
        best = math.inf
        for j in range(1, len(qs)):
            self.scenes[j].world.place(qs[j])
            self.groups[j].update()
            for i in range(j):
                best = min(best, self.scenes[i].world.distance_to_group(qs[i], self.groups[j]))
        return best
