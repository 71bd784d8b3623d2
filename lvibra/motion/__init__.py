"""Ruckig segments, primitives, sampled trajectories and their files, and the cached motion model."""

from lvibra.motion.build import build_motion_model
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive, Step
from lvibra.motion.ruckig_adapter import RuckigLimits, Segment, plan_brake, plan_path_brake, plan_segment
from lvibra.motion.stats import BuildStats
from lvibra.motion.trajectory import (
    SegmentSpan,
    Trajectory,
    TrajectoryBuilder,
    read_trajectories,
    read_trajectory,
    with_tool_path,
    write_trajectories,
    write_trajectory,
)

__all__ = [
    "BuildStats",
    "MotionModel",
    "Primitive",
    "RuckigLimits",
    "Segment",
    "SegmentSpan",
    "Step",
    "Trajectory",
    "TrajectoryBuilder",
    "build_motion_model",
    "plan_brake",
    "plan_path_brake",
    "plan_segment",
    "read_trajectories",
    "read_trajectory",
    "with_tool_path",
    "write_trajectories",
    "write_trajectory",
]
