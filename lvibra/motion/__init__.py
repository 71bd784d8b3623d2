"""Ruckig segments, sampled trajectories, motion primitives and the cached motion model."""

from lvibra.motion.model import MotionModel, build_motion_model
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_brake, plan_segment
from lvibra.motion.trajectory import Primitive, SegmentSpan, Step, Trajectory

__all__ = [
    "MotionModel",
    "Primitive",
    "RuckigLimits",
    "SegmentSpan",
    "Step",
    "Trajectory",
    "build_motion_model",
    "plan_brake",
    "plan_segment",
]
