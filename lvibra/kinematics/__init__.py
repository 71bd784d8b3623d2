"""Robot models (URDF -> Pinocchio) and inverse kinematics."""

from lvibra.kinematics.ik import IKOptions, IKResult, solve_ik
from lvibra.kinematics.robot import JointLimits, Robot, example_robot_data_dir, tool_down_rotation

__all__ = ["IKOptions", "IKResult", "JointLimits", "Robot", "example_robot_data_dir", "solve_ik", "tool_down_rotation"]
