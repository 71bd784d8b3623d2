"""lvibra: the L-VIBRA assembly cell with real kinematics.

A society of agents runs a robot assembly cell; every action is executed in a kinematic model
of a real manipulator (Pinocchio IK, Ruckig jerk-limited trajectories, python-fcl collision
checks), and the task time that results is what the L-VIBRA control agent minimises.

The public API (everything else stays importable from the module that defines it)::

    import lvibra
    spec = lvibra.load_cell("panda", rows=3, cols=3)
    model = lvibra.build_motion_model(spec)        # cached on disk
    model.move_s, model.assemble_s, model.clean_s  # durations [s]
    trajectory = model.trajectory([model.move("home", "c4")])
    plan = lvibra.plan_table(spec, model, lvibra.TableState.parse("PT,T,*;P,*,*;*,*,PT"), "exact")
    run = lvibra.CellSimulator(spec, model).run(lvibra.TableState.parse("P,T,*;*,PT,*;*,*,P"),
                                                "fixed", humans_per_min=12, seed=1)

``import lvibra`` is instant: each name is imported from its module when first used, so the
command line (which imports this package first) starts and handles signals before Pinocchio,
FCL and NumPy load.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from lvibra._version import __version__

if TYPE_CHECKING:  # the same names, eagerly, for type checkers and editors
    from lvibra.cell.layout import Layout
    from lvibra.cell.shared import SharedCellSpec, load_shared_cell
    from lvibra.cell.spec import CellSpec, load_cell
    from lvibra.cell.table import TableState
    from lvibra.errors import LvibraError
    from lvibra.kinematics.ik import solve_ik
    from lvibra.kinematics.robot import Robot, tool_down_rotation
    from lvibra.learning.mdp import time_mdp
    from lvibra.learning.policy import Policy, load_policy
    from lvibra.learning.solve import plan_table
    from lvibra.learning.solvers.exact import solve_table, value_iteration
    from lvibra.learning.solvers.team_plan import plan_team
    from lvibra.learning.tabular.config import QConfig
    from lvibra.learning.tabular.train import target_for, train_policy
    from lvibra.motion.build import build_motion_model
    from lvibra.motion.model import MotionModel
    from lvibra.motion.trajectory import Trajectory, read_trajectory, write_trajectory
    from lvibra.sim.simulator import CellSimulator
    from lvibra.society.authority import Authority
    from lvibra.task.build import build_team

_EXPORTS = {
    "Layout": "lvibra.cell.layout",
    "CellSpec": "lvibra.cell.spec",
    "SharedCellSpec": "lvibra.cell.shared",
    "load_shared_cell": "lvibra.cell.shared",
    "load_cell": "lvibra.cell.spec",
    "TableState": "lvibra.cell.table",
    "LvibraError": "lvibra.errors",
    "solve_ik": "lvibra.kinematics.ik",
    "Robot": "lvibra.kinematics.robot",
    "tool_down_rotation": "lvibra.kinematics.robot",
    "QConfig": "lvibra.learning.tabular.config",
    "solve_table": "lvibra.learning.solvers.exact",
    "value_iteration": "lvibra.learning.solvers.exact",
    "build_team": "lvibra.task.build",
    "time_mdp": "lvibra.learning.mdp",
    "Policy": "lvibra.learning.policy",
    "load_policy": "lvibra.learning.policy",
    "plan_table": "lvibra.learning.solve",
    "plan_team": "lvibra.learning.solvers.team_plan",
    "target_for": "lvibra.learning.tabular.train",
    "train_policy": "lvibra.learning.tabular.train",
    "build_motion_model": "lvibra.motion.build",
    "MotionModel": "lvibra.motion.model",
    "Trajectory": "lvibra.motion.trajectory",
    "read_trajectory": "lvibra.motion.trajectory",
    "write_trajectory": "lvibra.motion.trajectory",
    "CellSimulator": "lvibra.sim.simulator",
    "Authority": "lvibra.society.authority",
}
"""Each public name -> the module that defines it."""

__all__ = [
    "Authority",
    "CellSimulator",
    "CellSpec",
    "Layout",
    "LvibraError",
    "MotionModel",
    "Policy",
    "QConfig",
    "Robot",
    "SharedCellSpec",
    "TableState",
    "Trajectory",
    "__version__",
    "build_motion_model",
    "build_team",
    "load_cell",
    "load_policy",
    "load_shared_cell",
    "plan_table",
    "plan_team",
    "read_trajectory",
    "solve_ik",
    "solve_table",
    "target_for",
    "time_mdp",
    "tool_down_rotation",
    "train_policy",
    "value_iteration",
    "write_trajectory",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'lvibra' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain one
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
