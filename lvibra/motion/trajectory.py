"""Sampled joint trajectories and their two file formats, JSON and CSV (both read and written).

JSON: ``{"joint_names": [...], "dt": s, "t": [...], "q": [[...]], "qd": [[...]],
"qdd": [[...]], "segments": [{"label", "action", "from", "to", "t0", "t1"}, ...]}``.

CSV: a header ``t, segment, q_<joint>..., qd_<joint>..., qdd_<joint>...`` and one row per
sample; ``segment`` is the label of the segment the sample belongs to (a sample on a boundary
belongs to the segment it starts). Reading a CSV rebuilds the segments from runs of equal
labels; their action and locations are not in the CSV and come back empty.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import OutputError, TrajectoryFormatError
from lvibra.io import JSON_DIGITS, atomic_write_text, write_json

FORMATS = (".json", ".csv")
"""The file name endings :func:`write_trajectory` and :func:`read_trajectory` know."""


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

    @property
    def duration(self) -> float:
        """t of the last sample [s]."""
        return float(self.t[-1]) if len(self.t) else 0.0

    def segment_index(self) -> np.ndarray:
        """For every sample, the index of the segment it belongs to (a sample on a boundary
        belongs to the segment it starts)."""
        starts = np.array([s.t0 for s in self.segments])
        return np.clip(np.searchsorted(starts, self.t + 1e-9, side="right") - 1, 0, None)

    def to_dict(self) -> dict[str, object]:
        """The trajectory JSON format."""
        return {
            "joint_names": list(self.joint_names),
            "dt": self.dt,
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qd": self.qd.tolist(),
            "qdd": self.qdd.tolist(),
            "segments": [s.to_dict() for s in self.segments],
        }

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
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryFormatError(
                f"not an lvibra trajectory: {exc}; expected keys joint_names, dt, t, q, qd, qdd, "
                "segments with q/qd/qdd of shape (len(t), len(joint_names))"
            ) from None
        if dt <= 0:
            raise TrajectoryFormatError(f"trajectory dt = {dt} s must be > 0")
        return cls(names, dt, t, q, qd, qdd, segments)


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


def trajectory_csv(trajectory: Trajectory) -> str:
    """One row per sample: ``t, segment, q_<joint>..., qd_<joint>..., qdd_<joint>...``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = trajectory.joint_names
    writer.writerow(
        ["t", "segment"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names]
        + [f"qdd_{n}" for n in names]
    )
    labels = [trajectory.segments[i].label for i in trajectory.segment_index()] if trajectory.segments else []
    for k in range(len(trajectory.t)):
        writer.writerow(
            [repr(float(trajectory.t[k])), labels[k] if labels else ""]
            + [repr(float(v)) for v in trajectory.q[k]]
            + [repr(float(v)) for v in trajectory.qd[k]]
            + [repr(float(v)) for v in trajectory.qdd[k]]
        )
    return out.getvalue()


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"trajectory file {str(path)!r}: use a .json or .csv name")
    return suffix


def write_trajectory(path: Path | str, trajectory: Trajectory) -> None:
    """Write a trajectory as JSON, or as CSV when ``path`` ends in ``.csv``; atomically."""
    path = Path(path)
    if _suffix(path) == ".csv":
        atomic_write_text(path, trajectory_csv(trajectory))
    else:
        write_json(path, trajectory.to_dict())


def _from_csv(text: str, path: Path) -> Trajectory:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or rows[0][:2] != ["t", "segment"] or (len(rows[0]) - 2) % 3:
        raise TrajectoryFormatError(
            f"{path}: not an lvibra trajectory CSV; the header must be t, segment, then q_, qd_ and "
            "qdd_ columns for every joint"
        )
    n = (len(rows[0]) - 2) // 3
    names = tuple(h.removeprefix("q_") for h in rows[0][2 : 2 + n])
    samples = [(line, r) for line, r in enumerate(rows[1:], 2) if r]  # blank lines carry nothing
    values = np.empty((len(samples), 1 + 3 * n))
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
    return Trajectory(names, dt, t, values[:, 1 : 1 + n], values[:, 1 + n : 1 + 2 * n], values[:, 1 + 2 * n :],
                      tuple(spans))


def read_trajectory(path: Path | str) -> Trajectory:
    """Read a trajectory file written by lvibra, JSON or CSV by its name's ending."""
    path = Path(path)
    try:
        suffix = _suffix(path)
    except OutputError as exc:
        raise TrajectoryFormatError(str(exc)) from None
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
