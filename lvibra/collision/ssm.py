"""Speed-and-separation monitoring (ISO/TS 15066:2016, clause 5.5.4).

The protective separation distance

    S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r

is how close a human may come before the robot must be stopping: v_h the human's speed, v_r
the robot's, T_r the reaction and T_s the stopping time, S_s the robot's stopping distance, C
the intrusion distance, Z_d and Z_r the position uncertainties of human and robot.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from lvibra.cell.spec import SafetySpec
from lvibra.kinematics.robot import Robot
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_brake


def protective_separation_distance(
    safety: SafetySpec, robot_speed: float, stopping_distance: float, stopping_time: float | None = None
) -> float:
    """S_p [m] for a robot moving at ``robot_speed`` [m/s] that stops within
    ``stopping_distance`` [m], in ``stopping_time`` [s] (default: the cell file's T_s)."""
    t_s = safety.stopping_time if stopping_time is None else stopping_time
    return (
        safety.human_speed * (safety.reaction_time + t_s)
        + robot_speed * safety.reaction_time
        + stopping_distance
        + safety.intrusion_distance
        + safety.human_position_uncertainty
        + safety.robot_position_uncertainty
    )


def point_speeds(robot: Robot, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Linear speed [m/s] of every joint frame and of the tool, from the joint velocities
    through the Jacobians."""
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    speeds = []
    for joint in range(1, model.njoints):
        jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        speeds.append(np.linalg.norm(jac[:3] @ qd))
    jac = pin.getFrameJacobian(model, data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    speeds.append(np.linalg.norm(jac[:3] @ qd))
    return np.array(speeds)


def _joint_frames(world, joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (J, 3, 3) and origins (J, 3) of ``joints`` after forward kinematics."""
    data = world.robot.data
    return np.array([data.oMi[j].rotation for j in joints]), np.array([data.oMi[j].translation for j in joints])


def _ends(world, rotations: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """(M, 2, 3) world positions of the ends of every moving shape's segment."""
    row = world.moving_rows
    return np.matmul(world.moving_axes, rotations[row].transpose(0, 2, 1)) + origins[row][:, None, :]


def surface_speed(world, q: np.ndarray, qd: np.ndarray) -> float:
    """v_r: the fastest point of the robot's moving collision shapes [m/s]. Every shape lies
    inside a sphere swept along a segment on its link; a point p of that link moves at
    v_j + w_j x (p - o_j) (the twist of its joint j through the Jacobian), whose norm is
    largest at an end of the segment, plus |w_j| times the radius."""
    robot = world.robot
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    joints, row = world.moving_joints, world.moving_rows
    twists = np.array([pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) @ qd for j in joints])
    rotations, origins = _joint_frames(world, joints)
    ends = _ends(world, rotations, origins)
    v, w = twists[row, :3], twists[row, 3:]
    speeds = np.linalg.norm(v[:, None, :] + np.cross(w[:, None, :], ends - origins[row][:, None, :]), axis=2).max(axis=1)
    return float(np.max(speeds + np.linalg.norm(w, axis=1) * world.moving_radii))


def surface_path_length(world, configurations) -> float:
    """The longest polyline path [m] of any point of the robot's moving collision shapes
    through ``configurations``: between two of them a point moves at most as far as the
    farther end of its shape's segment plus the rotation angle times the radius."""
    model, data = world.robot.model, world.robot.data
    joints, row = world.moving_joints, world.moving_rows
    travelled = np.zeros(len(world.moving))
    previous = None
    for q in configurations:
        pin.forwardKinematics(model, data, q)
        rotations, origins = _joint_frames(world, joints)
        ends = _ends(world, rotations, origins)
        if previous is not None:
            r0, e0 = previous
            trace = np.sum(rotations * r0, axis=(1, 2))  # trace(R1 R0^T) per joint
            cos = np.clip((trace - 1.0) / 2.0, -1.0, 1.0)
            travelled += np.linalg.norm(ends - e0, axis=2).max(axis=1) + np.arccos(cos)[row] * world.moving_radii
        previous = (rotations, ends)
    return float(travelled.max(initial=0.0))


def robot_speed(robot: Robot, q: np.ndarray, qd: np.ndarray) -> float:
    """v_r: the fastest point among the joint frames and the tool [m/s]."""
    return float(np.max(point_speeds(robot, q, qd)))


def stopping_distance(
    robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, limits: RuckigLimits, period: float
) -> float:
    """S_s: the longest path [m] a joint frame or the tool travels while the arm brakes from
    (q, qd, qdd) to standstill with Ruckig's fastest jerk-limited stop."""
    if not np.any(qd) and not np.any(qdd):
        return 0.0
    brake = plan_brake(q, qd, qdd, limits, period)
    qs, _, _ = brake.sample(period)
    return path_length(robot, qs)


def path_length(robot: Robot, configurations) -> float:
    """The longest polyline path [m] of a joint frame or the tool through ``configurations``."""
    model, data = robot.model, robot.data
    points = []
    for sample in configurations:
        pin.forwardKinematics(model, data, sample)
        pin.updateFramePlacement(model, data, robot.tool_frame_id)
        points.append(np.vstack([*(data.oMi[j].translation for j in range(1, model.njoints)),
                                 data.oMf[robot.tool_frame_id].translation]))
    if len(points) < 2:
        return 0.0
    return float(np.max(np.sum(np.linalg.norm(np.diff(np.array(points), axis=0), axis=2), axis=0)))
