"""lvibra: the L-VIBRA assembly cell with real kinematics.

A society of agents runs a robot assembly cell; every action is executed in a kinematic model
of a real manipulator (Pinocchio IK, Ruckig jerk-limited trajectories, python-fcl collision
checks), and the task time that results is what the L-VIBRA control agent minimises.

The public API::

    import lvibra
    spec = lvibra.load_cell("panda", rows=3, cols=3)
    model = lvibra.build_motion_model(spec)        # cached on disk
    model.move_s, model.assemble_s, model.clean_s  # durations [s]
    trajectory = model.trajectory([model.move("home", "c4")])
    plan = lvibra.plan_table(spec, model, lvibra.TableState.parse("PT,T,*;P,*,*;*,*,PT"), "exact")
    run = lvibra.CellSimulator(spec, model).run(lvibra.TableState.parse("P,T,*;*,PT,*;*,*,P"),
                                                "fixed", humans_per_min=12, seed=1)
"""

from lvibra._version import __version__

from lvibra.cell.grid import Grid
from lvibra.cell.layout import HOME, PACK
from lvibra.cell.spec import CellSpec, available_cells, load_cell
from lvibra.cell.table import Content, TableState
from lvibra.collision.sweep import PathCheck, check_line
from lvibra.collision.world import CollisionWorld
from lvibra.errors import (
    CacheError,
    CellSpecError,
    CollisionError,
    LvibraError,
    MotionError,
    RobotModelError,
    TrajectoryFormatError,
    UnreachablePoseError,
)
from lvibra.kinematics.ik import IKOptions, IKResult, solve_ik
from lvibra.kinematics.robot import JointLimits, Robot, tool_down_rotation
from lvibra.learning.exact import solve_table, value_iteration
from lvibra.learning.mdp import CellMDP, paper_mdp, time_mdp
from lvibra.learning.policy import Policy, load_policy
from lvibra.learning.qlearning import QConfig, train
from lvibra.learning.solve import plan_table
from lvibra.motion.build import build_motion_model
from lvibra.motion.model import MotionModel
from lvibra.motion.stats import BuildStats
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_brake, plan_path_brake, plan_segment
from lvibra.motion.primitive import Primitive, Step
from lvibra.motion.trajectory import SegmentSpan, Trajectory, read_trajectory, write_trajectory
from lvibra.sim.cell import CellSimulator, SimResult

__all__ = [
    "HOME",
    "PACK",
    "BuildStats",
    "CacheError",
    "CellMDP",
    "CellSimulator",
    "CellSpec",
    "CellSpecError",
    "CollisionError",
    "CollisionWorld",
    "Content",
    "Grid",
    "IKOptions",
    "IKResult",
    "JointLimits",
    "LvibraError",
    "MotionError",
    "MotionModel",
    "PathCheck",
    "Policy",
    "Primitive",
    "QConfig",
    "Robot",
    "RobotModelError",
    "RuckigLimits",
    "SegmentSpan",
    "SimResult",
    "Step",
    "TableState",
    "Trajectory",
    "TrajectoryFormatError",
    "UnreachablePoseError",
    "__version__",
    "available_cells",
    "build_motion_model",
    "check_line",
    "load_cell",
    "load_policy",
    "paper_mdp",
    "plan_brake",
    "plan_path_brake",
    "plan_segment",
    "plan_table",
    "read_trajectory",
    "solve_ik",
    "solve_table",
    "time_mdp",
    "tool_down_rotation",
    "train",
    "value_iteration",
    "write_trajectory",
]
