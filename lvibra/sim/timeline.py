"""Timeline: everything that happened in a simulated cell, with its time; JSON and a Gantt chart.

Records messages, grants, preemptions, action starts and ends, human events and world updates.
The JSON carries, for every intrusion, the human's capsules sampled at the control tick, so
that anyone can audit the safety distance with their own tools:
``"humans": [{"id": 0, "t": [...], "capsules": [{"name": "hand", "radius": 0.05,
"a": [[x, y, z], ...], "b": [[x, y, z], ...]}, ...]}, ...]`` (world frame [m]).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import LvibraError
from lvibra.io import atomic_write_bytes, write_json


@dataclass(frozen=True)
class Event:
    """One thing that happened at time ``t`` [s]."""

    t: float
    kind: str
    """"message", "grant", "preempt", "release", "action_start", "action_end", "brake",
    "resume", "replan", "world_update", "human_enter", "human_reach", "human_deed",
    "human_leave"."""
    agent: str = ""
    detail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        out: dict[str, Any] = {"t": self.t, "kind": self.kind}
        if self.agent:
            out["agent"] = self.agent
        out.update(self.detail)
        return out


@dataclass
class HumanTrack:
    """One intrusion's capsules sampled at the control tick."""

    id: int
    t: list[float] = field(default_factory=list)
    capsules: dict[str, tuple[float, list[list[float]], list[list[float]]]] = field(default_factory=dict)

    def add(self, t: float, segments: dict[str, tuple[np.ndarray, np.ndarray]], radii: dict[str, float]) -> None:
        """Record the capsules at time ``t`` [s]."""
        self.t.append(t)
        for name, (a, b) in segments.items():
            radius, aa, bb = self.capsules.setdefault(name, (radii[name], [], []))
            aa.append([float(v) for v in a])
            bb.append([float(v) for v in b])

    def to_dict(self) -> dict[str, Any]:
        """The ``humans[i]`` JSON form."""
        return {
            "id": self.id,
            "t": self.t,
            "capsules": [{"name": n, "radius": r, "a": a, "b": b} for n, (r, a, b) in self.capsules.items()],
        }


class Timeline:
    """Events in time order, plus the human tracks."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.humans: list[HumanTrack] = []

    def add(self, t: float, kind: str, agent: str = "", **detail: Any) -> None:
        """Record an event; times never go backwards."""
        if self.events and t < self.events[-1].t - 1e-12:
            raise LvibraError(f"timeline event at {t} s is before the previous one at {self.events[-1].t} s")
        self.events.append(Event(t, kind, agent, detail))

    def holdings(self, resource: str = "manipulator") -> list[tuple[str, float, float]]:
        """(agent, from, to) intervals during which each agent held ``resource``."""
        open_: dict[str, float] = {}
        out = []
        for e in self.events:
            if e.detail.get("resource") != resource:
                continue
            if e.kind == "grant":
                open_.setdefault(e.agent, e.t)
            elif e.kind in ("release", "preempt") and e.agent in open_:
                out.append((e.agent, open_.pop(e.agent), e.t))
        end = self.events[-1].t if self.events else 0.0
        out += [(agent, t0, end) for agent, t0 in open_.items()]
        return sorted(out, key=lambda x: (x[1], x[0]))

    def intervals(self, start: str, stop: str) -> list[tuple[float, float]]:
        """Intervals between events of kind ``start`` and the next ``stop``."""
        out, t0 = [], None
        for e in self.events:
            if e.kind == start and t0 is None:
                t0 = e.t
            elif e.kind == stop and t0 is not None:
                out.append((t0, e.t))
                t0 = None
        if t0 is not None:
            out.append((t0, self.events[-1].t))
        return out

    def to_dict(self) -> dict[str, Any]:
        """The timeline JSON."""
        return {"events": [e.to_dict() for e in self.events], "humans": [h.to_dict() for h in self.humans]}

    def write_json(self, path: Path | str) -> None:
        """Write the timeline JSON atomically."""
        write_json(path, self.to_dict())

    def write_gantt(self, path: Path | str, title: str = "") -> None:
        """A Gantt chart PNG: one row per agent (when it held the manipulator), preemptions and
        human presence shaded."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # An agent granted the arm and preempted at the same instant never used it: no bar.
        holdings = [h for h in self.holdings() if h[2] > h[1]]
        agents = sorted({a for a, _, _ in holdings}) or ["(none)"]
        fig, ax = plt.subplots(figsize=(10, 1.9 + 0.5 * len(agents)), dpi=110)
        colours = plt.get_cmap("tab10")
        for row, agent in enumerate(agents):
            bars = [(t0, t1 - t0) for a, t0, t1 in holdings if a == agent]
            ax.broken_barh(bars, (row - 0.35, 0.7), color=colours(row % 10), label=agent)
        for i, (t0, t1) in enumerate(self.intervals("human_enter", "human_leave")):
            ax.axvspan(t0, t1, color="tab:red", alpha=0.12, label="human in the cell" if i == 0 else None)
        for i, (t0, t1) in enumerate(self.intervals("brake", "resume")):
            ax.axvspan(t0, t1, color="k", alpha=0.15, hatch="//", label="preempted: brake and hold" if i == 0 else None)
        ax.set_yticks(range(len(agents)), agents)
        ax.set_xlabel("time [s]")
        ax.set_title(title or "who held the manipulator")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), fontsize=7, ncol=6, frameon=False)
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png")
        plt.close(fig)
        atomic_write_bytes(path, buffer.getvalue())
