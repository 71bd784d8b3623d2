"""Sampled joint trajectories and their file formats, JSON, CSV and MCAP (all read and written).

JSON: ``{"joint_names": [...], "dt": s, "t": [...], "q": [[...]], "qd": [[...]],
"qdd": [[...]], "segments": [{"label", "action", "from", "to", "t0", "t1"}, ...]}``, and
``"tool_pose": [[x, y, z, qx, qy, qz, qw], ...]`` when the trajectory carries its tool path.

CSV: a header ``t, segment, q_<joint>..., qd_<joint>..., qdd_<joint>...`` (then
``tool_x, tool_y, tool_z, tool_qx, tool_qy, tool_qz, tool_qw`` with the tool path) and one row
per sample; ``segment`` is the label of the segment the sample belongs to (a sample on a
boundary belongs to the segment it starts). Reading a CSV rebuilds the segments from runs of
equal labels; their action and locations are not in the CSV and come back empty.

MCAP: ROS 2 messages, see :mod:`lvibra.motion.mcap_file`.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lvibra.errors import OutputError, TrajectoryFormatError
from lvibra.io import JSON_DIGITS, atomic_write_bytes, atomic_write_text, write_json
from lvibra.motion.primitive import StepKind

if TYPE_CHECKING:
    from lvibra.kinematics.robot import Robot

FORMATS = (".json", ".csv", ".mcap")
"""The file name endings :func:`write_trajectory` and :func:`read_trajectory` know."""
TOOL_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
"""The columns of a tool pose: position [m], then the unit quaternion (w last, as in ROS)."""


@dataclass(frozen=True)
class SegmentSpan:
    """A labelled stretch of a sampled trajectory."""

    label: str
    action: str
    start: str
    end: str
    t0: float
    """[s]"""
    t1: float
    """[s]"""

    def to_dict(self) -> dict[str, object]:
        """The JSON form (``from``/``to`` for the locations)."""
        return {
            "label": self.label,
            "action": self.action,
            "from": self.start,
            "to": self.end,
            "t0": self.t0,
            "t1": self.t1,
        }


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory sampled every ``dt``: ``t`` (K,), ``q``, ``qd``, ``qdd`` (K, n)."""

    joint_names: tuple[str, ...]
    dt: float
    """Sampling period [s]."""
    t: np.ndarray
    """Sample times [s]."""
    q: np.ndarray
    """Positions [rad]."""
    qd: np.ndarray
    """Velocities [rad/s]."""
    qdd: np.ndarray
    """Accelerations [rad/s^2]."""
    segments: tuple[SegmentSpan, ...]
    tool: np.ndarray | None = None
    """world_T_tool at every sample (K, 7): x, y, z [m], qx, qy, qz, qw (:data:`TOOL_FIELDS`);
    None unless asked for (:func:`with_tool_path`)."""

    def __post_init__(self) -> None:
        if self.tool is not None and np.shape(self.tool) != (len(self.t), len(TOOL_FIELDS)):
            raise TrajectoryFormatError(
                f"tool poses of shape {np.shape(self.tool)}; expected ({len(self.t)}, 7): "
                "x, y, z, qx, qy, qz, qw at every sample"
            )

    @property
    def duration(self) -> float:
        """t of the last sample [s]."""
        return float(self.t[-1]) if len(self.t) else 0.0

    def segment_index(self) -> np.ndarray:
        """For every sample, the index of the segment it belongs to (a sample on a boundary
        belongs to the segment it starts)."""
        starts = np.array([s.t0 for s in self.segments])
        return np.clip(np.searchsorted(starts, self.t + 1e-9, side="right") - 1, 0, None)

    def gripper_events(self) -> tuple[tuple[float, bool], ...]:
        """When the gripper closes and opens, read from the segment labels: ``(t [s], closed)``.

        It closes at the start of every grasp dwell and opens at the start of the release dwell
        of the same action; a grasp that found no piece (the action's next gripper dwell is not
        its release, or another action begins first) opens at the end of its dwell.
        """
        events: list[tuple[float, bool]] = []
        spans = self.segments
        for i, span in enumerate(spans):
            if _step(span.label) is not StepKind.GRASP:
                continue
            events.append((span.t0, True))
            job = _job(span.label)
            opened = span.t1 if span.action == "assemble_fail" else None
            for later in spans[i + 1:] if opened is None else ():
                if _step(later.label) is StepKind.RELEASE and _job(later.label) == job:
                    opened = later.t0
                    break
                if _step(later.label) is StepKind.GRASP or _job(later.label) != job:
                    opened = span.t1
                    break
            if opened is not None:  # None: the trajectory ends with the piece in the gripper
                events.append((opened, False))
        return tuple(events)

    def to_dict(self) -> dict[str, object]:
        """The trajectory JSON format."""
        data: dict[str, object] = {
            "joint_names": list(self.joint_names),
            "dt": self.dt,
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qd": self.qd.tolist(),
            "qdd": self.qdd.tolist(),
            "segments": [s.to_dict() for s in self.segments],
        }
        if self.tool is not None:
            data["tool_pose"] = self.tool.tolist()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Trajectory:
        """Read the trajectory JSON format; raises TrajectoryFormatError when it is not one."""
        try:
            names = tuple(str(n) for n in data["joint_names"])
            dt = float(data["dt"])
            t = np.asarray(data["t"], dtype=float)
            q, qd, qdd = (
                np.asarray(data[k], dtype=float).reshape(len(t), len(names)) for k in ("q", "qd", "qdd")
            )
            segments = tuple(
                SegmentSpan(
                    str(s["label"]), str(s["action"]), str(s["from"]), str(s["to"]),
                    float(s["t0"]), float(s["t1"]),
                )
                for s in data["segments"]
            )
            tool = None if data.get("tool_pose") is None else \
                np.asarray(data["tool_pose"], dtype=float).reshape(len(t), len(TOOL_FIELDS))
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryFormatError(
                f"not an lvibra trajectory: {exc}; expected keys joint_names, dt, t, q, qd, qdd, "
                "segments with q/qd/qdd of shape (len(t), len(joint_names)) and tool_pose, when "
                "there is one, of shape (len(t), 7)"
            ) from None
        if dt <= 0:
            raise TrajectoryFormatError(f"trajectory dt = {dt} s must be > 0")
        return cls(names, dt, t, q, qd, qdd, segments, tool)


def _job(label: str) -> str:
    """The action a span belongs to: ``"assemble c0"`` of ``"assemble c0: grasp"`` and of
    ``"brake: assemble c0"``."""
    for stop in ("brake: ", "hold: "):
        label = label.removeprefix(stop)
    return label.split(": ")[0]


def _step(label: str) -> StepKind | None:
    """The step a span's label names after its action (``"assemble c0: grasp"``), if any."""
    action, _, step = label.rpartition(": ")
    if not action or action in ("brake", "hold"):
        return None
    try:
        return StepKind(step)
    except ValueError:
        return None


def with_tool_path(trajectory: Trajectory, robot: Robot) -> Trajectory:
    """``trajectory`` with the pose of ``robot``'s tool frame at every sample (forward
    kinematics, in the world frame: the cell's base pose is in the model)."""
    return replace(trajectory, tool=robot.tool_poses(trajectory.q))


class TrajectoryBuilder:
    """Joins sampled pieces that follow one another into one :class:`Trajectory`.

    Each piece is K+1 samples at whole periods, its first sample where the previous piece
    ended (that sample is kept once). Sample times are counted in periods from ``k0`` and
    rounded to 1 ns, so they sit exactly on the period grid.
    """

    def __init__(self, joint_names: tuple[str, ...], period: float, k0: int = 0) -> None:
        self.joint_names = tuple(joint_names)
        self.period = period
        self.k0 = k0
        self._k = k0
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._spans: list[SegmentSpan] = []

    def _time(self, k: int) -> float:
        return round(k * self.period, JSON_DIGITS)

    def add(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, label: str, action: str, start: str,
            end: str, merge: bool = False) -> None:
        """Append a piece of ``len(q)`` samples under a span; with ``merge`` a span that
        continues the previous one with the same label, action and locations extends it."""
        first = 1 if self._parts else 0
        self._parts.append((q[first:], qd[first:], qdd[first:]))
        k = len(q) - 1
        t0, t1 = self._time(self._k), self._time(self._k + k)
        self._k += k
        last = self._spans[-1] if self._spans else None
        if merge and last is not None and (last.label, last.action, last.start, last.end) == (label, action, start, end) \
                and last.t1 == t0:
            self._spans[-1] = replace(last, t1=t1)
        else:
            self._spans.append(SegmentSpan(label, action, start, end, t0, t1))

    def hold(self, q: np.ndarray, steps: int, label: str, action: str, start: str, end: str,
             merge: bool = False) -> None:
        """Append ``steps`` periods standing still at ``q``."""
        held = np.repeat(np.asarray(q)[None, :], steps + 1, axis=0)
        zero = np.zeros_like(held)
        self.add(held, zero, zero, label, action, start, end, merge)

    def build(self) -> Trajectory:
        """The joined trajectory."""
        names = self.joint_names
        if not self._parts:
            return Trajectory(names, self.period, np.zeros(0), *(np.zeros((0, len(names))),) * 3, ())
        q, qd, qdd = (np.concatenate([p[i] for p in self._parts]) for i in range(3))
        t = np.round((self.k0 + np.arange(len(q))) * self.period, JSON_DIGITS)
        return Trajectory(names, self.period, t, q, qd, qdd, tuple(self._spans))


# --- files --------------------------------------------------------------------------------------


TOOL_COLUMNS = tuple(f"tool_{f}" for f in TOOL_FIELDS)
"""The CSV columns of the tool path, after the joints'."""


def trajectory_csv(trajectory: Trajectory) -> str:
    """One row per sample: ``t, segment, q_<joint>..., qd_<joint>..., qdd_<joint>...`` and,
    with the tool path, ``tool_x, ..., tool_qw``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = trajectory.joint_names
    tool = trajectory.tool
    writer.writerow(
        ["t", "segment"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names]
        + [f"qdd_{n}" for n in names] + (list(TOOL_COLUMNS) if tool is not None else [])
    )
    labels = [trajectory.segments[i].label for i in trajectory.segment_index()] if trajectory.segments else []
    for k in range(len(trajectory.t)):
        writer.writerow(
            [repr(float(trajectory.t[k])), labels[k] if labels else ""]
            + [repr(float(v)) for v in trajectory.q[k]]
            + [repr(float(v)) for v in trajectory.qd[k]]
            + [repr(float(v)) for v in trajectory.qdd[k]]
            + ([repr(float(v)) for v in tool[k]] if tool is not None else [])
        )
    return out.getvalue()


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"trajectory file {str(path)!r}: use a .json, .csv or .mcap name")
    return suffix


def write_trajectory(path: Path | str, trajectory: Trajectory) -> None:
    """Write a trajectory as JSON, as CSV when ``path`` ends in ``.csv``, as MCAP (ROS 2
    messages) when it ends in ``.mcap``; atomically."""
    path = Path(path)
    suffix = _suffix(path)
    if suffix == ".csv":
        atomic_write_text(path, trajectory_csv(trajectory))
    elif suffix == ".mcap":
        write_trajectories(path, {"": trajectory})
    else:
        write_json(path, trajectory.to_dict())


def write_trajectories(path: Path | str, arms: dict[str, Trajectory]) -> None:
    """Write several arms' trajectories, on one time base, to one MCAP file, each arm's topics
    under ``/<arm>`` (the arm named ``""``: at the root); atomically."""
    from lvibra.motion.mcap_file import trajectory_mcap

    path = Path(path)
    if path.suffix.lower() != ".mcap":
        raise OutputError(f"trajectory file {str(path)!r}: several arms' trajectories go to one .mcap file")
    atomic_write_bytes(path, trajectory_mcap(arms))


def _from_csv(text: str, path: Path) -> Trajectory:
    rows = list(csv.reader(io.StringIO(text)))
    tool = bool(rows) and tuple(rows[0][-len(TOOL_COLUMNS):]) == TOOL_COLUMNS
    joints = len(rows[0]) - 2 - (len(TOOL_COLUMNS) if tool else 0) if rows else 0
    if not rows or rows[0][:2] != ["t", "segment"] or joints % 3:
        raise TrajectoryFormatError(
            f"{path}: not an lvibra trajectory CSV; the header must be t, segment, then q_, qd_ and "
            "qdd_ columns for every joint (then the tool_ columns, if any)"
        )
    n = joints // 3
    names = tuple(h.removeprefix("q_") for h in rows[0][2 : 2 + n])
    samples = [(line, r) for line, r in enumerate(rows[1:], 2) if r]  # blank lines carry nothing
    values = np.empty((len(samples), len(rows[0]) - 1))
    for k, (line, r) in enumerate(samples):
        try:
            if len(r) != len(rows[0]):
                raise ValueError(f"{len(r)} columns")
            values[k] = [float(v) for v in [r[0], *r[2:]]]
        except ValueError as exc:
            raise TrajectoryFormatError(
                f"{path}: line {line} is not a sample of {len(rows[0])} columns (t, segment, numbers): {exc}"
            ) from None
    t = values[:, 0]
    labels = [r[1] for _, r in samples]
    spans: list[SegmentSpan] = []
    for k, label in enumerate(labels):
        if not spans or spans[-1].label != label:
            if spans:
                spans[-1] = replace(spans[-1], t1=float(t[k]))
            spans.append(SegmentSpan(label, "", "", "", float(t[k]), float(t[k])))
    if spans:
        spans[-1] = replace(spans[-1], t1=float(t[-1]))
    dt = round(float(t[1] - t[0]), JSON_DIGITS) if len(t) > 1 else 0.0
    if len(t) > 1 and not dt > 0:
        raise TrajectoryFormatError(f"{path}: sample times must increase, got dt = {dt} s")
    return Trajectory(names, dt, t, values[:, 1 : 1 + n], values[:, 1 + n : 1 + 2 * n], values[:, 1 + 2 * n : 1 + 3 * n],
                      tuple(spans), values[:, 1 + 3 * n :] if tool else None)


def read_trajectory(path: Path | str) -> Trajectory:
    """Read a trajectory file written by lvibra, JSON, CSV or MCAP by its name's ending (an
    MCAP file of one arm; :func:`read_trajectories` reads every arm's)."""
    path = Path(path)
    try:
        suffix = _suffix(path)
    except OutputError as exc:
        raise TrajectoryFormatError(str(exc)) from None
    if suffix == ".mcap":
        arms = read_trajectories(path)
        if len(arms) != 1:
            raise TrajectoryFormatError(f"{path} holds the trajectories of {len(arms)} arms "
                                        f"({', '.join(arms)}); read them with read_trajectories")
        return next(iter(arms.values()))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryFormatError(f"{path}: cannot read the trajectory file: {exc}") from None
    if suffix == ".csv":
        return _from_csv(text, path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajectoryFormatError(f"{path}: cannot read trajectory JSON: {exc}") from None
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"{path}: a trajectory file holds a JSON object")
    return Trajectory.from_dict(data)


def read_trajectories(path: Path | str) -> dict[str, Trajectory]:
    """Every arm's trajectory in an MCAP file written by lvibra, by arm name (``""``: the one
    arm of a single-arm cell)."""
    from lvibra.motion.mcap_file import read_mcap

    return {arm: Trajectory.from_dict(data) for arm, data in read_mcap(Path(path)).items()}
