"""What ``cell show`` reports about a motion model: every location's pose and how well IK hit it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from lvibra.cell.spec import CellSpec
from lvibra.kinematics.robot import Robot, tool_down_rotation
from lvibra.motion.model import MotionModel


@dataclass(frozen=True)
class LocationStatus:
    """One location of a motion model, checked by forward kinematics of its joints."""

    name: str
    xyz: np.ndarray
    """Target tool position, world frame [m]."""
    given: bool
    """True for home, whose joints the cell file gives (no IK)."""
    position_error_m: float
    """|FK(q) - target| [m] (0 for home)."""
    rotation_error_rad: float
    """Angle between FK(q)'s tool rotation and the tool-down target [rad] (0 for home)."""


def location_status(spec: CellSpec, model: MotionModel, robot: Robot | None = None) -> list[LocationStatus]:
    """Every location of ``model`` with its IK residual, from forward kinematics."""
    robot = robot or Robot(spec)
    target_rotation = tool_down_rotation(spec.motion.tool_yaw)
    out = []
    for i, name in enumerate(model.locations):
        xyz = model.location_xyz[i]
        if i == model.layout.home_location:
            out.append(LocationStatus(name, xyz, True, 0.0, 0.0))
            continue
        pose = robot.tool_pose(model.location_q[i])
        e_p = float(np.linalg.norm(pose.translation - xyz))
        e_r = float(np.linalg.norm(pin.log3(target_rotation @ pose.rotation.T)))
        out.append(LocationStatus(name, xyz, False, e_p, e_r))
    return out
