"""The MCAP trajectory format: ROS 2 messages (CDR, ``ros2msg`` schemas) in one ``.mcap`` file,
which ``ros2 bag`` and Foxglove read, written and read with the ``mcap`` libraries (no ROS).

Topics, under ``/<arm>`` for each arm of a shared cell (at the root for one arm):

- ``joint_trajectory`` (``trajectory_msgs/msg/JointTrajectory``): the whole executed
  trajectory as one message, every sample a point (positions, velocities, accelerations;
  ``time_from_start`` from the first sample, the header's stamp).
- ``gripper/closed`` (``std_msgs/msg/Bool``): False at the start, then True when the gripper
  closes and False when it opens (:meth:`Trajectory.gripper_events`).
- ``segment`` (``std_msgs/msg/String``): each segment's label at its start.
- ``tool_path`` (``nav_msgs/msg/Path``), with the tool path only: the tool frame's pose at every
  sample, frame ``world``.

Time: every log, publish and header time is the trajectory's own time in nanoseconds from 0
(the plan's start), never the wall clock. A metadata record ``lvibra`` keeps what ROS messages
have no field for (the sampling period, each segment's action and locations), so lvibra reads
its own files back whole. The same trajectories give the same bytes: no clock, fixed chunk size,
zstd at its default level.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from lvibra.errors import TrajectoryFormatError
from lvibra.io import JSON_DIGITS, dumps_json
from lvibra.motion import ros_messages as msg

FRAME = "world"
"""The frame of the tool poses: the cell's world frame (each arm's base pose is in its model)."""
CHUNK_BYTES = 1 << 20
"""Chunk size of the files [bytes] (fixed, so the bytes depend on the content only)."""
METADATA = "lvibra"
TOPICS = ("joint_trajectory", "gripper/closed", "segment", "tool_path")


class Span(Protocol):
    """What the writer reads of a segment (:class:`lvibra.motion.trajectory.SegmentSpan`)."""

    @property
    def label(self) -> str: ...

    @property
    def t0(self) -> float: ...

    def to_dict(self) -> dict[str, object]: ...


class Track(Protocol):
    """What the writer reads of a trajectory (:class:`lvibra.motion.trajectory.Trajectory`):
    this module knows the trajectory by its fields only, so that the trajectory module can
    write MCAP through it."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def dt(self) -> float: ...

    @property
    def t(self) -> np.ndarray: ...

    @property
    def q(self) -> np.ndarray: ...

    @property
    def qd(self) -> np.ndarray: ...

    @property
    def qdd(self) -> np.ndarray: ...

    @property
    def segments(self) -> Sequence[Span]: ...

    @property
    def tool(self) -> np.ndarray | None: ...

    def gripper_events(self) -> tuple[tuple[float, bool], ...]: ...


def _ns(t: float) -> int:
    return round(float(t) * 1e9)


def _prefix(arm: str) -> str:
    return f"/{arm}/" if arm else "/"


def trajectory_mcap(arms: Mapping[str, Track]) -> bytes:
    """The MCAP bytes of the arms' trajectories (by arm name; ``""`` for a single arm)."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    out = io.BytesIO()
    writer = Writer(out, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
    schemas = {name: writer.register_msgdef(name, msg.schema(name))
               for name in (msg.JOINT_TRAJECTORY, msg.BOOL, msg.STRING, msg.PATH)}
    messages: list[tuple[int, int, str, str, dict[str, Any]]] = []
    for i, (arm, track) in enumerate(arms.items()):
        topic, start = _prefix(arm), _ns(track.t[0]) if len(track.t) else 0
        messages.append((start, i, topic + "joint_trajectory", msg.JOINT_TRAJECTORY, _joint_trajectory(track, start)))
        events = ((track.t[0] if len(track.t) else 0.0, False), *track.gripper_events())
        messages += [(_ns(t), i, topic + "gripper/closed", msg.BOOL, {"data": closed}) for t, closed in events]
        messages += [(_ns(s.t0), i, topic + "segment", msg.STRING, {"data": s.label}) for s in track.segments]
        if track.tool is not None:
            messages.append((start, i, topic + "tool_path", msg.PATH, _path(track, start)))
    # In time order (the arms' messages of one instant in the arms' order), as a recorder writes.
    for sequence, (ns, _, topic, datatype, message) in enumerate(sorted(messages, key=lambda m: m[:2])):
        writer.write_message(topic, schemas[datatype], message, log_time=ns, publish_time=ns, sequence=sequence)
    writer.add_metadata(METADATA, {
        "format": "lvibra trajectory 1",
        "arms": dumps_json({arm: {"dt": track.dt, "segments": [s.to_dict() for s in track.segments]}
                            for arm, track in arms.items()}),
    })
    writer.finish()
    return out.getvalue()


def _header(ns: int) -> dict[str, Any]:
    return {"stamp": msg.stamp(ns), "frame_id": FRAME}


def _joint_trajectory(track: Track, start: int) -> dict[str, Any]:
    from_start = [msg.stamp(_ns(t) - start) for t in track.t]
    points = [{"positions": q, "velocities": qd, "accelerations": qdd, "effort": [], "time_from_start": s}
              for q, qd, qdd, s in zip(track.q.tolist(), track.qd.tolist(), track.qdd.tolist(), from_start)]
    return {"header": _header(start), "joint_names": list(track.joint_names), "points": points}


def _path(track: Track, start: int) -> dict[str, Any]:
    assert track.tool is not None
    poses = [{"header": _header(_ns(t)),
              "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
             for t, (x, y, z, qx, qy, qz, qw) in zip(track.t.tolist(), track.tool.tolist())]
    return {"header": _header(start), "poses": poses}


# --- reading ------------------------------------------------------------------------------------


def read_mcap(path: Path) -> dict[str, dict[str, Any]]:
    """Every arm's trajectory in an lvibra MCAP file, in the trajectory JSON form
    (:meth:`Trajectory.from_dict`), by arm name. TrajectoryFormatError when the file cannot be
    read, is not MCAP, is damaged or truncated, or holds no joint trajectory."""
    from mcap.exceptions import McapError
    from zstandard import ZstdError

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TrajectoryFormatError(f"{path}: cannot read the trajectory file: {exc.strerror or exc}") from None
    try:
        return _read(data, path)
    except (McapError, ZstdError, EOFError, ValueError, KeyError, IndexError, TypeError, AttributeError,
            struct.error, RuntimeError, UnicodeDecodeError, MemoryError, RecursionError) as exc:
        raise TrajectoryFormatError(
            f"{path}: not a readable lvibra MCAP trajectory ({type(exc).__name__}: {str(exc)[:120] or 'damaged'}); "
            "expected an MCAP file with trajectory_msgs/msg/JointTrajectory on <arm>/joint_trajectory"
        ) from None


def _topic(name: str) -> tuple[str, str]:
    """(arm, topic) of a channel: ``("west", "segment")`` of ``/west/segment``; ("", "") for
    a topic lvibra does not write."""
    for topic in TOPICS:
        if name == f"/{topic}":
            return "", topic
        if name.startswith("/") and name.endswith(f"/{topic}"):
            return name[1 : -len(topic) - 1], topic
    return "", ""


def _read(data: bytes, path: Path) -> dict[str, dict[str, Any]]:
    from mcap.reader import SeekingReader
    from mcap_ros2.decoder import DecoderFactory

    # A record cannot be larger than the file: a damaged length is an error, not an allocation.
    reader = SeekingReader(io.BytesIO(data), validate_crcs=True, decoder_factories=[DecoderFactory()],
                           record_size_limit=len(data))
    extra: dict[str, Any] = {}
    for record in reader.iter_metadata():
        if record.name == METADATA:
            extra = json.loads(record.metadata["arms"])
    arms: dict[str, dict[str, Any]] = {}
    tools: dict[str, np.ndarray] = {}
    labels: dict[str, list[tuple[float, str]]] = {}
    wanted = {"joint_trajectory": msg.JOINT_TRAJECTORY, "tool_path": msg.PATH, "segment": msg.STRING}
    for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
        arm, topic = _topic(channel.topic)
        if topic not in wanted or schema is None or schema.name != wanted[topic]:
            continue
        if topic == "joint_trajectory":
            if arm in arms:
                raise ValueError(f"two joint trajectories on {channel.topic}")
            arms[arm] = _trajectory(decoded)
        elif topic == "tool_path":
            tools[arm] = _tool(decoded)
        else:
            labels.setdefault(arm, []).append((round(message.log_time * 1e-9, JSON_DIGITS), decoded.data))
    if not arms:
        raise TrajectoryFormatError(f"{path} holds no trajectory_msgs/msg/JointTrajectory on a joint_trajectory topic")
    for arm, trajectory in arms.items():
        t = trajectory["t"]
        tool = tools.get(arm)
        if tool is not None and len(tool) != len(t):
            raise ValueError(f"{len(tool)} tool poses for {len(t)} samples")
        known = extra.get(arm)
        if known is not None:  # lvibra wrote it
            dt, segments = known["dt"], known["segments"]
        else:
            dt = round(float(t[1] - t[0]), JSON_DIGITS) if len(t) > 1 else 1.0
            segments = _spans(labels.get(arm, []), float(t[-1]) if len(t) else 0.0)
        trajectory.update(dt=dt, segments=segments, tool_pose=tool)
    return arms


def _trajectory(decoded: Any) -> dict[str, Any]:
    start = msg.nanoseconds(decoded.header.stamp)
    points = decoded.points
    t = np.array([round((start + msg.nanoseconds(p.time_from_start)) * 1e-9, JSON_DIGITS) for p in points])
    names = list(decoded.joint_names)
    values = {key: np.array([getattr(p, key) for p in points], dtype=float).reshape(len(points), len(names))
              for key in ("positions", "velocities", "accelerations")}
    return {"joint_names": names, "t": t, "q": values["positions"], "qd": values["velocities"],
            "qdd": values["accelerations"]}


def _tool(decoded: Any) -> np.ndarray:
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
                      p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w] for p in decoded.poses],
                    dtype=float).reshape(len(decoded.poses), 7)


def _spans(labels: list[tuple[float, str]], end: float) -> list[dict[str, object]]:
    """Segments from the segment topic alone (a file another tool wrote): each label until the
    next one starts; their action and locations come back empty."""
    ends = [t for t, _ in labels[1:]] + [end] * bool(labels)
    return [{"label": label, "action": "", "from": "", "to": "", "t0": t0, "t1": t1}
            for (t0, label), t1 in zip(labels, ends, strict=True)]
