"""Robot: a cell file's URDF loaded into Pinocchio, with its limits and forward kinematics."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from lvibra.cell.spec import CellSpec
from lvibra.errors import CellSpecError, RobotModelError
from lvibra.kinematics.urdf import (
    example_robot_data_dir,
    load_urdf,
    package_dirs,
    robot_file,
)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, each an (n,) array."""

    lower: np.ndarray
    """Lower position limit [rad]."""
    upper: np.ndarray
    """Upper position limit [rad]."""
    velocity: np.ndarray
    """Maximum |velocity| [rad/s]."""
    acceleration: np.ndarray
    """Maximum |acceleration| [rad/s^2]."""
    jerk: np.ndarray
    """Maximum |jerk| [rad/s^3]."""


def pose_to_se3(pose: tuple[float, ...] | np.ndarray) -> pin.SE3:
    """x, y, z [m], roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll)) as an SE3."""
    x, y, z, roll, pitch, yaw = (float(v) for v in pose)
    return pin.SE3(pin.rpy.rpyToMatrix(roll, pitch, yaw), np.array([x, y, z]))


def tool_down_rotation(yaw: float) -> np.ndarray:
    """World rotation of a tool pointing down (tool z = -world z), turned by ``yaw`` [rad]."""
    return pin.rpy.rpyToMatrix(np.pi, 0.0, yaw)


class Robot:
    """A manipulator: Pinocchio model and collision geometry, limits, tool frame.

    The base pose of the cell file is baked into the model, so every placement Pinocchio
    returns is in the world frame. Locked joints (the gripper fingers) are removed from the
    model at their configured position.
    """

    def __init__(self, spec: CellSpec) -> None:
        self.spec = spec
        self.robots_dir = example_robot_data_dir()
        urdf = robot_file(spec, "urdf")
        self.urdf_path: Path = urdf
        """The URDF file ``robot.urdf`` resolved to (see :mod:`lvibra.kinematics.urdf`)."""
        model, collision = load_urdf(spec, urdf, package_dirs(spec))
        _apply_base_pose(model, collision, pose_to_se3(spec.robot.base_pose))
        model, collision = _lock_joints(model, collision, spec)
        self.model: pin.Model = model
        self.collision_model: pin.GeometryModel = collision
        self.data = model.createData()
        self.geometry_data = pin.GeometryData(collision)

        if model.nq != model.nv:
            odd = [f"{model.names[j]} ({model.joints[j].shortname()})" for j in range(1, model.njoints)
                   if model.joints[j].nq != model.joints[j].nv]
            raise RobotModelError(
                f"{urdf.name} has joints that are not one number each: {', '.join(odd)}; lvibra "
                "takes revolute, continuous and prismatic joints: make the others fixed "
                "(type=\"fixed\") in the URDF"
            )
        self._check_joint_counts(urdf.name)
        if not model.existFrame(spec.robot.tool_frame):
            frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise CellSpecError(
                f"robot.tool_frame = {spec.robot.tool_frame!r} is not a frame of {urdf.name}; "
                f"its links: {', '.join(frames)}",
                field="robot.tool_frame",
                source=spec.source or None,
            )
        self.tool_frame_id = model.getFrameId(spec.robot.tool_frame)
        frame = model.frames[self.tool_frame_id]
        if frame.type not in (pin.FrameType.BODY, pin.FrameType.OP_FRAME) or frame.parentJoint == 0:
            what = "does not move with the arm" if frame.parentJoint == 0 else f"is a {frame.type.name.lower()} frame"
            moving = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == model.njoints - 1]
            raise CellSpecError(
                f"robot.tool_frame = {spec.robot.tool_frame!r} {what}; name a link the arm carries, e.g. "
                f"{', '.join(moving[-3:])}",
                field="robot.tool_frame",
                source=spec.source or None,
            )
        self.limits = self._limits()
        self.home = np.array(spec.robot.home, dtype=float)
        outside = np.flatnonzero((self.home < self.limits.lower) | (self.home > self.limits.upper))
        if outside.size:
            j = int(outside[0])
            raise CellSpecError(
                f"robot.home[{j}] = {self.home[j]} rad is outside {self.joint_names[j]}'s range "
                f"[{self.limits.lower[j]}, {self.limits.upper[j]}] rad",
                field="robot.home",
                source=spec.source or None,
            )

    def _check_joint_counts(self, urdf: str) -> None:
        """robot.home first (it is the list a user edits), then every limits list, against
        the URDF's movable joints."""
        spec, nq = self.spec, self.model.nq
        joints = f"{urdf} has {nq} movable joints ({', '.join(self.joint_names)})"
        if len(spec.robot.home) != nq:
            raise CellSpecError(
                f"robot.home has {len(spec.robot.home)} values but {joints}: robot.home must "
                f"have {nq} joint positions",
                field="robot.home",
                source=spec.source or None,
            )
        for key in ("velocity", "acceleration", "jerk"):
            values = getattr(spec.limits, key)
            if values and len(values) != nq:
                raise CellSpecError(
                    f"limits.{key} has {len(values)} values but {joints}: give one value per "
                    "joint",
                    field=f"limits.{key}",
                    source=spec.source or None,
                )

    def _limits(self) -> JointLimits:
        lim = self.spec.limits
        velocity = np.array(lim.velocity) if lim.velocity else self.model.velocityLimit.copy()
        if np.any(velocity <= 0):
            raise RobotModelError(
                f"the URDF gives no velocity limit for some joints ({velocity.tolist()} rad/s); "
                "set limits.velocity in the cell file"
            )
        return JointLimits(
            lower=self.model.lowerPositionLimit.copy(),
            upper=self.model.upperPositionLimit.copy(),
            velocity=velocity,
            acceleration=np.array(lim.acceleration, dtype=float),
            jerk=np.array(lim.jerk, dtype=float),
        )

    @property
    def name(self) -> str:
        """The cell's name (``"panda"``)."""
        return self.spec.name

    @property
    def dof(self) -> int:
        """Number of movable joints."""
        return self.model.nq

    @cached_property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in configuration order."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def urdf(self) -> str:
        """The URDF path as the cell file gives it (:attr:`urdf_path` is where it was found)."""
        return self.spec.robot.urdf

    def tool_pose(self, q: np.ndarray) -> pin.SE3:
        """Forward kinematics: world_T_tool at configuration ``q`` [rad]."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tool_frame_id).copy()

    def tool_positions(self, qs: np.ndarray) -> np.ndarray:
        """(K, 3) tool positions [m] for a (K, n) array of configurations."""
        out = np.empty((len(qs), 3))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, q)
            out[k] = pin.updateFramePlacement(self.model, self.data, self.tool_frame_id).translation
        return out

    def tool_poses(self, qs: np.ndarray) -> np.ndarray:
        """(K, 7) world_T_tool for a (K, n) array of configurations: x, y, z [m], then the unit
        quaternion qx, qy, qz, qw (Pinocchio's ``SE3ToXYZQUAT``)."""
        out = np.empty((len(qs), 7))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, q)
            out[k] = pin.SE3ToXYZQUAT(pin.updateFramePlacement(self.model, self.data, self.tool_frame_id))
        return out

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) tool Jacobian in the world-aligned tool frame (linear rows first)."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    def geometry_placements(self, q: np.ndarray) -> list[pin.SE3]:
        """World placement of every collision geometry object at ``q``."""
        pin.updateGeometryPlacements(
            self.model, self.data, self.collision_model, self.geometry_data, q
        )
        return list(self.geometry_data.oMg)

    @cached_property
    def disabled_link_pairs(self) -> frozenset[frozenset[str]]:
        """Link pairs the SRDF says never need a self-collision check."""
        if not self.spec.robot.srdf:
            return frozenset()
        path = robot_file(self.spec, "srdf")
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise CellSpecError(
                f"robot.srdf = {self.spec.robot.srdf!r} cannot be read: {exc}",
                field="robot.srdf",
                source=self.spec.source or None,
            ) from None
        return frozenset(
            frozenset((e.get("link1", ""), e.get("link2", "")))
            for e in root.iter("disable_collisions")
        )

    def visual_model(self) -> pin.GeometryModel:
        """The URDF's visual geometry (meshes as the maker drew them), placed like
        :attr:`collision_model`: the base pose baked in, the locked joints removed, so its
        placements follow :attr:`model`'s configurations."""
        model, visual = load_urdf(self.spec, self.urdf_path, package_dirs(self.spec), pin.GeometryType.VISUAL)
        _apply_base_pose(model, visual, pose_to_se3(self.spec.robot.base_pose))
        return _lock_joints(model, visual, self.spec)[1]


def _apply_base_pose(model: pin.Model, collision: pin.GeometryModel, world_T_base: pin.SE3) -> None:
    """Move everything attached to the universe by ``world_T_base``."""
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = world_T_base * model.jointPlacements[j]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = world_T_base * frame.placement
    for obj in collision.geometryObjects:
        if obj.parentJoint == 0:
            obj.placement = world_T_base * obj.placement


def _lock_joints(
    model: pin.Model, collision: pin.GeometryModel, spec: CellSpec
) -> tuple[pin.Model, pin.GeometryModel]:
    if not spec.robot.locked_joints:
        return model, collision
    q_ref = pin.neutral(model)
    ids = []
    for name, value in spec.robot.locked_joints:
        if not model.existJointName(name):
            names = [model.names[i] for i in range(1, model.njoints)]
            raise CellSpecError(
                f"robot.locked_joints.{name}: no such joint; joints: {', '.join(names)}",
                field=f"robot.locked_joints.{name}",
                source=spec.source or None,
            )
        jid = model.getJointId(name)
        iq = model.idx_qs[jid]
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not lo <= value <= hi:
            # Outside its range a finger sweeps absurd volumes: a swept check would never end.
            prismatic = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismatic")
            unit = "m" if model.joints[jid].shortname().startswith(prismatic) else "rad"
            raise CellSpecError(
                f"robot.locked_joints.{name} = {value!r} {unit} is outside {name}'s range "
                f"[{lo:g}, {hi:g}] {unit} in the URDF",
                field=f"robot.locked_joints.{name}",
                source=spec.source or None,
            )
        q_ref[iq] = value
        ids.append(jid)
    reduced, (reduced_collision,) = pin.buildReducedModel(model, [collision], ids, q_ref)
    return reduced, reduced_collision
