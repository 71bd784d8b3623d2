"""Primitives (labelled sequences of rest-to-rest steps) and sampled Trajectories."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lvibra.errors import TrajectoryFormatError
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_segment


@dataclass(frozen=True)
class Step:
    """One rest-to-rest piece of a primitive: a joint move, or a dwell when ``q0 == q1``."""

    label: str
    """What the step does: ``"move"``, ``"descend"``, ``"grasp"``, ``"lift"``, ..."""
    q0: np.ndarray = field(repr=False)
    """Start configuration [rad]."""
    q1: np.ndarray = field(repr=False)
    """End configuration [rad]."""
    duration: float
    """Length [s]: Ruckig's time-optimal duration, or the dwell time."""
    dwell: bool = False
    """True for a hold in place (grasp, release)."""

    def reversed(self) -> Step:
        """The same step run backwards."""
        return Step(_REVERSED_LABEL.get(self.label, self.label), self.q1, self.q0, self.duration, self.dwell)


_REVERSED_LABEL = {"lift": "descend", "descend": "lift"}


@dataclass(frozen=True)
class Primitive:
    """One action's motion: ``moveTo``, ``assemble``, its failed attempt, or ``clean``."""

    action: str
    """``"move"``, ``"assemble"``, ``"assemble_fail"`` or ``"clean"``."""
    start: str
    """Location it starts from."""
    end: str
    """Location it ends at."""
    cell: str
    """The cell it acts on (the target cell of a move)."""
    steps: tuple[Step, ...]

    @property
    def label(self) -> str:
        """``"move home->c0"``, ``"assemble c0"``, ..."""
        if self.action in ("move", "connect"):
            return f"move {self.start}->{self.end}"
        return f"{self.action} {self.cell}"

    @property
    def duration(self) -> float:
        """Total time [s] (whole sampling periods; rounded to 1 ns against summation noise)."""
        return round(float(sum(s.duration for s in self.steps)), 9)

    @property
    def q_start(self) -> np.ndarray:
        """First configuration [rad]."""
        return self.steps[0].q0

    @property
    def q_end(self) -> np.ndarray:
        """Last configuration [rad]."""
        return self.steps[-1].q1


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
        """The trajectory JSON format (see README: "Trajectory files")."""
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


def sample_primitives(
    primitives: Sequence[Primitive],
    limits: RuckigLimits,
    period: float,
    joint_names: Iterable[str],
) -> Trajectory:
    """Sample primitives back to back into one trajectory.

    Each step is planned again with Ruckig (deterministic, so it reproduces the step's
    duration) and sampled every ``period`` [s]; consecutive primitives must meet.
    """
    names = tuple(joint_names)
    qs: list[np.ndarray] = []
    qds: list[np.ndarray] = []
    qdds: list[np.ndarray] = []
    spans: list[SegmentSpan] = []
    t_now = 0
    previous: Primitive | None = None
    for primitive in primitives:
        if previous is not None and not np.allclose(previous.q_end, primitive.q_start, atol=1e-9):
            raise TrajectoryFormatError(
                f"{primitive.label} does not start where {previous.label} ends"
            )
        previous = primitive
        for step in primitive.steps:
            if step.dwell or np.array_equal(step.q0, step.q1):
                k = round(step.duration / period)
                q = np.repeat(step.q0[None, :], k + 1, axis=0)
                qd = np.zeros_like(q)
                qdd = np.zeros_like(q)
            else:
                segment = plan_segment(step.q0, step.q1, limits, period, primitive.label)
                q, qd, qdd = segment.sample(period)
            start = 1 if qs else 0
            qs.append(q[start:])
            qds.append(qd[start:])
            qdds.append(qdd[start:])
            k = len(q) - 1
            label = primitive.label if step.label == primitive.action else f"{primitive.label}: {step.label}"
            spans.append(
                SegmentSpan(label, primitive.action, primitive.start, primitive.end,
                            t_now * period, (t_now + k) * period)
            )
            t_now += k
    if not qs:
        return Trajectory(names, period, np.zeros(0), *(np.zeros((0, len(names))),) * 3, ())
    q = np.concatenate(qs)
    return Trajectory(
        names, period, np.arange(len(q)) * period, q, np.concatenate(qds), np.concatenate(qdds),
        tuple(spans),
    )
