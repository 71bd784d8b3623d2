"""How fast and how far the robot's points move: v_r and S_s of speed-and-separation monitoring.

The surface functions bound every point of the robot's moving collision shapes (what a person
can touch); the joint-frame functions look at the joint origins and the tool only.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from lvibra.collision.world import CollisionWorld
from lvibra.kinematics.robot import Robot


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


def _joint_frames(world: CollisionWorld, joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (J, 3, 3) and origins (J, 3) of ``joints`` after forward kinematics."""
    oMi = world.robot.data.oMi
    frames = np.array([oMi[j].homogeneous for j in joints])  # one read per joint, not two
    return np.ascontiguousarray(frames[:, :3, :3]), np.ascontiguousarray(frames[:, :3, 3])


def _ends(world: CollisionWorld, rotations: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """(M, 2, 3) world positions of the ends of every moving shape's segment."""
    row = world.moving_rows
    return np.matmul(world.moving_axes, rotations[row].transpose(0, 2, 1)) + origins[row][:, None, :]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcast: numpy's cross, term for term, without its
    argument handling (most of its cost on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def shape_segments(world: CollisionWorld, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moving shapes at ``q``: (M, 2, 3) world positions of their segments' ends [m] (each
    shape lies within :attr:`CollisionWorld.moving_radii` of its segment) and (M, 3, 3) the
    rotations of the links that carry them."""
    pin.forwardKinematics(world.robot.model, world.robot.data, q)
    rotations, origins = _joint_frames(world, world.moving_joints)
    return _ends(world, rotations, origins), rotations[world.moving_rows]


def surface_speed(world: CollisionWorld, q: np.ndarray, qd: np.ndarray) -> float:
    """v_r: the fastest point of the robot's moving collision shapes [m/s]. Every shape lies
    inside a sphere swept along a segment on its link; a point p of that link moves at
    v_j + w_j x (p - o_j) (the twist of its joint j through the Jacobian), whose norm is
    largest at an end of the segment, plus |w_j| times the radius."""
    return _surface_speed(world, q, qd)[0]


def _surface_speed(world: CollisionWorld, q: np.ndarray, qd: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`surface_speed`, and the joints' rotations and the shapes' segment ends at ``q``
    (the forward kinematics it did)."""
    robot = world.robot
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    joints, row = world.moving_joints, world.moving_rows
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    twists = np.array([pin.getJointJacobian(model, data, j, frame) @ qd for j in joints])
    rotations, origins = _joint_frames(world, joints)
    ends = _ends(world, rotations, origins)
    v, w = twists[row, :3], twists[row, 3:]
    speeds = np.linalg.norm(v[:, None, :] + _cross(w[:, None, :], ends - origins[row][:, None, :]), axis=2).max(axis=1)
    return float(np.max(speeds + np.linalg.norm(w, axis=1) * world.moving_radii)), rotations, ends


def surface_path_length(world: CollisionWorld, configurations: Iterable[np.ndarray]) -> float:
    """The longest polyline path [m] of any point of the robot's moving collision shapes
    through ``configurations``: between two of them a point moves at most as far as the
    farther end of its shape's segment plus the rotation angle times the radius."""
    return _path_length(world, configurations, None)


def surface_speed_and_path_length(world: CollisionWorld, q: np.ndarray, qd: np.ndarray,
                                  configurations: list[np.ndarray]) -> tuple[float, float]:
    """:func:`surface_speed` at (``q``, ``qd``) and :func:`surface_path_length` through
    ``configurations``, the same figures bit for bit; the path's forward kinematics at its
    first configuration is the speed's where that is ``q`` (S_p's stop starts where the arm
    is)."""
    speed, rotations, ends = _surface_speed(world, q, qd)
    if configurations and np.array_equal(configurations[0], q):
        return speed, _path_length(world, configurations[1:], (rotations, ends))
    return speed, _path_length(world, configurations, None)


def _path_length(world: CollisionWorld, configurations: Iterable[np.ndarray],
                 previous: tuple[np.ndarray, np.ndarray] | None) -> float:
    """:func:`surface_path_length` through ``configurations``, after the one whose rotations
    and segment ends are ``previous`` (None: none before them)."""
    model, data = world.robot.model, world.robot.data
    joints, row = world.moving_joints, world.moving_rows
    travelled = np.zeros(len(world.moving))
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


def lever_arms(world: CollisionWorld) -> np.ndarray | None:
    """(nv,) for every joint, an upper bound l_j [m] of the distance from its origin to any point
    of the moving collision shapes it carries (on its link and every link after it), in every
    configuration: a shape's reach from its own joint (the farther end of its segment plus its
    radius) plus the lengths of the joint offsets back along the chain to j. None for a robot
    with joints other than revolute ones.

    With revolute joints a point p of link i moves at sum_j qd_j a_j x (p - o_j) over the joints
    j up to i, so no point moves faster than sum_j |qd_j| l_j, nor, between two configurations,
    farther than sum_j |dq_j| l_j (along the joint-space line between them); and the rotation
    angle of a link is at most sum_j |dq_j|. So :func:`surface_speed` is at most
    sum_j |qd_j| l_j and :func:`surface_path_length` through configurations on one joint-space
    line at most sum_j |q_last,j - q_first,j| l_j (its chords run one way along the line)."""
    model = world.robot.model
    if any(joint.nq != 1 or joint.nv != 1 or not joint.shortname().startswith("JointModelR")
           or joint.shortname().startswith("JointModelRUB") for joint in list(model.joints)[1:]):
        return None
    arms = np.zeros(model.nv)
    for shape in world.moving:
        reach = float(np.max(np.linalg.norm(shape.axis, axis=1))) + shape.radius
        j = shape.joint
        while j > 0:
            v = model.joints[j].idx_v
            arms[v] = max(arms[v], reach)
            reach += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = model.parents[j]
    return arms


def robot_speed(robot: Robot, q: np.ndarray, qd: np.ndarray) -> float:
    """v_r: the fastest point among the joint frames and the tool [m/s]."""
    return float(np.max(point_speeds(robot, q, qd)))


def path_length(robot: Robot, configurations: Iterable[np.ndarray]) -> float:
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
