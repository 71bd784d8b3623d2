"""MCAP trajectory files: ROS 2 messages that the mcap libraries decode on their own (not through
lvibra's reader) hold the same joint names, times, positions, gripper events and tool poses;
lvibra reads them back whole; the bytes depend on the trajectory only; damage is one line."""

from __future__ import annotations

import io
import json
import os
import time

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.errors import OutputError, TrajectoryFormatError
from lvibra.learning.modes import Solver
from lvibra.learning.solve import plan_table
from lvibra.motion import ros_messages
from lvibra.motion.trajectory import (
    read_trajectories,
    read_trajectory,
    with_tool_path,
    write_trajectories,
    write_trajectory,
)
from tests.conftest import robot_for

TABLE = "PT,T;P,*"


@pytest.fixture(scope="module")
def planned(panda_model):
    """The exact plan's executed trajectory on the 2x2 panda cell, with its tool path."""
    plan = plan_table(load_cell("panda", 2, 2), panda_model, TableState.parse(TABLE, 2, 2), Solver.EXACT, None)
    return with_tool_path(plan.trajectory(panda_model), robot_for("panda", 2, 2))


def decoded(path) -> dict[str, list]:
    """Every message of an MCAP file by topic, decoded by mcap-ros2-support alone:
    ``(log_time ns, schema name, message)``."""
    out: dict[str, list] = {}
    with open(path, "rb") as handle:
        reader = make_reader(handle, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros in reader.iter_decoded_messages(log_time_order=True):
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            out.setdefault(channel.topic, []).append((message.log_time, schema.name, ros))
    return out


def ns(seconds: float) -> int:
    return round(seconds * 1e9)


@pytest.mark.slow
def test_the_ros_messages_hold_the_trajectory(tmp_path, planned):
    path = tmp_path / "plan.mcap"
    write_trajectory(path, planned)
    topics = decoded(path)
    assert set(topics) == {"/joint_trajectory", "/gripper/closed", "/segment", "/tool_path"}
    [(log_time, name, message)] = topics["/joint_trajectory"]
    assert name == "trajectory_msgs/msg/JointTrajectory" and log_time == 0
    assert tuple(message.joint_names) == planned.joint_names and len(message.points) == len(planned.t)
    start = ros_messages.nanoseconds(message.header.stamp)
    times = [start + ros_messages.nanoseconds(p.time_from_start) for p in message.points]
    assert times == [ns(t) for t in planned.t]  # to the nanosecond
    for key, values in (("positions", planned.q), ("velocities", planned.qd), ("accelerations", planned.qdd)):
        assert np.array_equal([getattr(p, key) for p in message.points], values), key
    assert all(list(p.effort) == [] for p in message.points[:5])
    labels = [(t, m.data) for t, _, m in topics["/segment"]]
    assert labels == [(ns(s.t0), s.label) for s in planned.segments]


@pytest.mark.slow
def test_the_gripper_closes_at_each_grasp_and_opens_at_its_release(tmp_path, planned):
    path = tmp_path / "plan.mcap"
    write_trajectory(path, planned)
    events = [(t, name, m.data) for t, name, m in decoded(path)["/gripper/closed"]]
    assert {name for _, name, _ in events} == {"std_msgs/msg/Bool"}
    grasps = [s.t0 for s in planned.segments if s.label.endswith(": grasp")]
    releases = [s.t0 for s in planned.segments if s.label.endswith(": release")]
    assert len(grasps) == len(releases) == 2  # two pieces packed
    expected = [(0, False)] + sorted([(ns(t), True) for t in grasps] + [(ns(t), False) for t in releases])
    assert [(t, closed) for t, _, closed in events] == expected


@pytest.mark.slow
def test_the_tool_path_is_pinocchio_forward_kinematics_in_the_world_frame(tmp_path, planned):
    path = tmp_path / "plan.mcap"
    write_trajectory(path, planned)
    [(_, name, message)] = decoded(path)["/tool_path"]
    assert name == "nav_msgs/msg/Path" and message.header.frame_id == "world"
    assert len(message.poses) == len(planned.t)
    robot = robot_for("panda", 2, 2)
    model, data = robot.model, robot.model.createData()
    frame = model.getFrameId(load_cell("panda", 2, 2).robot.tool_frame)
    for k in np.linspace(0, len(planned.t) - 1, 7).astype(int):
        pose = message.poses[k]
        assert ros_messages.nanoseconds(pose.header.stamp) == ns(planned.t[k])
        pin.framesForwardKinematics(model, data, planned.q[k])
        world_T_tool = data.oMf[frame]
        p, o = pose.pose.position, pose.pose.orientation
        assert np.allclose([p.x, p.y, p.z], world_T_tool.translation, atol=1e-12)
        rotation = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix()
        assert np.allclose(rotation, world_T_tool.rotation, atol=1e-12)


@pytest.mark.slow
def test_lvibra_reads_its_file_back_whole(tmp_path, planned):
    path = tmp_path / "plan.mcap"
    write_trajectory(path, planned)
    back = read_trajectory(path)
    assert back.joint_names == planned.joint_names and back.dt == planned.dt
    for key in ("t", "q", "qd", "qdd", "tool"):
        assert np.array_equal(getattr(back, key), getattr(planned, key)), key
    assert back.segments == planned.segments and back.gripper_events() == planned.gripper_events()
    without = tmp_path / "bare.mcap"
    write_trajectory(without, planned.__class__(*[getattr(planned, f) for f in (
        "joint_names", "dt", "t", "q", "qd", "qdd", "segments")]))
    assert "/tool_path" not in decoded(without) and read_trajectory(without).tool is None


def test_the_same_trajectory_gives_the_same_bytes_whatever_the_clock(tmp_path, planned, monkeypatch):
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_trajectory(first, planned)
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_123_456_789)
    monkeypatch.setattr(time, "time", lambda: 1_700_000_000.5)
    write_trajectory(second, planned)
    assert first.read_bytes() == second.read_bytes()


def test_a_failed_write_leaves_the_old_file(tmp_path, planned, monkeypatch):
    path = tmp_path / "plan.mcap"
    path.write_bytes(b"the old file")

    def full_disk(*_):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    with pytest.raises(OutputError, match="No space left on device; the file was left as it was"):
        write_trajectory(path, planned)
    assert path.read_bytes() == b"the old file" and os.listdir(tmp_path) == ["plan.mcap"]


@pytest.mark.slow
def test_two_arms_each_on_their_own_topics(tmp_path, planned):
    path = tmp_path / "team.mcap"
    east = planned.__class__(("e1", "e2"), planned.dt, planned.t, planned.q[:, :2], planned.qd[:, :2],
                             planned.qdd[:, :2], ())
    write_trajectories(path, {"west": planned, "east": east})
    topics = decoded(path)
    assert {"/west/joint_trajectory", "/east/joint_trajectory", "/west/tool_path", "/west/gripper/closed"} <= set(topics)
    assert "/east/tool_path" not in topics
    assert [m.data for _, _, m in topics["/east/gripper/closed"]] == [False]  # open, and never used
    arms = read_trajectories(path)
    assert list(arms) == ["west", "east"] and arms["east"].joint_names == ("e1", "e2")
    assert np.array_equal(arms["east"].q, east.q) and np.array_equal(arms["west"].tool, planned.tool)
    with pytest.raises(TrajectoryFormatError, match=r"holds the trajectories of 2 arms \(west, east\)"):
        read_trajectory(path)
    with pytest.raises(OutputError, match="several arms' trajectories go to one .mcap file"):
        write_trajectories(tmp_path / "team.json", {"west": planned})


def test_a_joint_trajectory_another_tool_wrote_reads_too(tmp_path):
    # No lvibra metadata: the segments come from the segment topic, dt from the sample times.
    out = io.BytesIO()
    writer = Writer(out)
    trajectory = writer.register_msgdef(ros_messages.JOINT_TRAJECTORY, ros_messages.schema(ros_messages.JOINT_TRAJECTORY))
    label = writer.register_msgdef(ros_messages.STRING, ros_messages.schema(ros_messages.STRING))
    points = [{"positions": [0.1 * k, -0.2 * k], "velocities": [0.1, -0.2], "accelerations": [0.0, 0.0],
               "time_from_start": ros_messages.stamp(500_000_000 * k)} for k in range(3)]
    writer.write_message("/arm/joint_trajectory", trajectory, {"header": {"stamp": ros_messages.stamp(2_000_000_000)},
                         "joint_names": ["a", "b"], "points": points}, log_time=5)
    writer.write_message("/arm/segment", label, {"data": "reach"}, log_time=2_000_000_000)
    writer.write_message("/arm/segment", label, {"data": "place"}, log_time=2_500_000_000)
    writer.finish()
    path = tmp_path / "other.mcap"
    path.write_bytes(out.getvalue())
    arm = read_trajectories(path)["arm"]
    assert arm.joint_names == ("a", "b") and arm.t.tolist() == [2.0, 2.5, 3.0] and arm.dt == 0.5
    assert np.array_equal(arm.q, [[0.0, 0.0], [0.1, -0.2], [0.2, -0.4]])
    assert [(s.label, s.t0, s.t1) for s in arm.segments] == [("reach", 2.0, 2.5), ("place", 2.5, 3.0)]


def damaged(good: bytes) -> dict[str, bytes]:
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    return {
        "empty": b"",
        "half": good[: len(good) // 2],
        "all but the footer": good[:-20],
        "the magic only": good[:8],
        "a flipped byte": bytes(flipped),
        "JSON": json.dumps({"joint_names": []}).encode(),
    }


def test_a_damaged_file_gets_one_line(tmp_path, planned):
    good = tmp_path / "good.mcap"
    write_trajectory(good, planned)
    for what, data in damaged(good.read_bytes()).items():
        path = tmp_path / "bad.mcap"
        path.write_bytes(data)
        with pytest.raises(TrajectoryFormatError, match=r"bad\.mcap: not a readable lvibra MCAP trajectory") as err:
            read_trajectory(path)
        assert "\n" not in str(err.value), what
    with pytest.raises(TrajectoryFormatError, match="cannot read the trajectory file"):
        read_trajectory(tmp_path / "missing.mcap")


def test_an_mcap_without_a_joint_trajectory_says_so(tmp_path):
    out = io.BytesIO()
    writer = Writer(out)
    writer.write_message("/chatter", writer.register_msgdef(ros_messages.STRING, "string data\n"), {"data": "hi"},
                         log_time=0)
    writer.finish()
    path = tmp_path / "chatter.mcap"
    path.write_bytes(out.getvalue())
    with pytest.raises(TrajectoryFormatError, match="holds no trajectory_msgs/msg/JointTrajectory"):
        read_trajectory(path)
