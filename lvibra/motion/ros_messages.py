"""The ROS 2 message types of lvibra's MCAP files, as the ``ros2msg`` schemas rosbag2 writes.

The definitions are ROS 2's own (common_interfaces and rcl_interfaces, the same from Humble to
Kilted), written out here so that no ROS install is needed. A schema is the type's definition
followed by every type it uses, depth first, each after a line of 80 ``=`` and ``MSG: <type>``:
the form ``ros2 bag`` records and Foxglove reads.
"""

from __future__ import annotations

import re

DEFINITIONS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/Bool": "bool data\n",
    "std_msgs/String": "string data\n",
    "trajectory_msgs/JointTrajectory": (
        "std_msgs/Header header\nstring[] joint_names\ntrajectory_msgs/JointTrajectoryPoint[] points\n"
    ),
    "trajectory_msgs/JointTrajectoryPoint": (
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\n"
        "builtin_interfaces/Duration time_from_start\n"
    ),
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
}
"""Each type's fields (constants and comments left out: they do not change the encoding)."""

JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
BOOL = "std_msgs/msg/Bool"
STRING = "std_msgs/msg/String"
PATH = "nav_msgs/msg/Path"

_SEPARATOR = "=" * 80


def schema(datatype: str) -> str:
    """The ``ros2msg`` schema text of ``datatype`` (``"trajectory_msgs/msg/JointTrajectory"``)."""
    order: list[str] = []

    def visit(name: str) -> None:
        if name in order:
            return
        order.append(name)
        for field_type in re.findall(r"^(\w+/\w+)", DEFINITIONS[name], flags=re.MULTILINE):
            visit(field_type)

    visit(datatype.replace("/msg/", "/"))
    return DEFINITIONS[order[0]] + "".join(f"{_SEPARATOR}\nMSG: {name}\n{DEFINITIONS[name]}" for name in order[1:])


def stamp(ns: int) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` (or ``Duration``) of ``ns`` nanoseconds (>= 0)."""
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def nanoseconds(time: object) -> int:
    """The nanoseconds of a decoded ``builtin_interfaces/Time`` or ``Duration``."""
    return int(time.sec) * 1_000_000_000 + int(time.nanosec)  # type: ignore[attr-defined]
