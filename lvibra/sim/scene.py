"""Scene: what a simulated cell is made of, built once and shared by every episode: the cell
file, the motion model, the robot and its collision world, the people's bodies."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from lvibra.cell.grid import Grid
from lvibra.cell.spec import CellSpec
from lvibra.collision.world import CollisionWorld
from lvibra.errors import LvibraError
from lvibra.kinematics.robot import Robot
from lvibra.motion.model import MotionModel
from lvibra.motion.planner import MotionPlanner
from lvibra.sim.human import CAPSULES, Human

TARGET_ABOVE_PART = 0.03
"""A person's fingertips stop this far above the top of a part [m]."""


@dataclass(frozen=True, eq=False)
class Scene:
    """The static cell of a simulation."""

    spec: CellSpec
    model: MotionModel
    robot: Robot = field(repr=False)
    world: CollisionWorld = field(repr=False)
    """The robot's links, the table and fixtures (python-fcl)."""
    grid: Grid
    targets: np.ndarray = field(repr=False)
    """(N, 3) where a person's fingertips go at each cell, world frame [m]."""
    humans: list[Human] = field(repr=False)
    """The body of a person reaching into each cell (standing in front of it at the edge)."""
    radii: dict[str, float] = field(repr=False)
    """Radius of each of a person's capsules [m]."""
    tick_k: int
    """The control tick, in motion periods."""

    @classmethod
    def build(cls, spec: CellSpec, model: MotionModel) -> Scene:
        """The scene of ``spec`` with ``model`` (which must be of the same grid)."""
        if (model.rows, model.cols) != (spec.grid.rows, spec.grid.cols):
            raise LvibraError(
                f"the motion model is for a {model.rows}x{model.cols} grid, the cell for "
                f"{spec.grid.rows}x{spec.grid.cols}"
            )
        robot = Robot(spec)
        grid = Grid.from_spec(spec)
        top = spec.table.height + spec.grid.part_size[2] + TARGET_ABOVE_PART
        targets = np.column_stack([grid.centers[:, :2], np.full(grid.n_cells, top)])
        return cls(
            spec, model, robot, CollisionWorld(robot, spec), grid, targets,
            [Human(spec, target) for target in targets], dict(CAPSULES),
            round(spec.safety.control_tick / model.period),
        )

    @cached_property
    def planner(self) -> MotionPlanner:
        """Plans and sweeps the moves the motion model does not hold (from where an arm
        stopped off its path)."""
        return MotionPlanner(self.robot, self.world, self.spec)

    @property
    def period(self) -> float:
        """The motion period: the simulation's time step [s]."""
        return self.model.period
