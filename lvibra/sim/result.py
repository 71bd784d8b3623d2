"""SimResult: how a simulated task went, its JSON summary and its executed trajectory."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from lvibra.cell.sections import SafetySpec
from lvibra.cell.table import TableState
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder
from lvibra.sim.human import Intrusion
from lvibra.sim.monitor import Separation
from lvibra.sim.piece import BRAKE, HOLD, Piece
from lvibra.sim.timeline import EventKind, Timeline


def actions_of(timeline: Timeline) -> list[dict[str, Any]]:
    """Every finished action: agent, action, cell, start ``t0`` and end ``t1`` [s]; a move its
    worker gave up on the way also has ``"diverted": True``."""
    return [
        {"agent": e.agent, "action": e.detail["action"], "cell": e.detail["cell"], "t0": e.detail["t0"], "t1": e.t,
         **({"diverted": True} if e.detail.get("diverted") else {})}
        for e in timeline.events if e.kind is EventKind.ACTION_END
    ]


def ssm_parameters(safety: SafetySpec) -> dict[str, Any]:
    """The speed-and-separation parameters the run used (SI units), by their ISO/TS 15066 names,
    and the mode with its restart rule."""
    return {
        "v_h": safety.human_speed, "T_r": safety.reaction_time, "T_s": safety.stopping_time,
        "C": safety.intrusion_distance, "Z_d": safety.human_position_uncertainty,
        "Z_r": safety.robot_position_uncertainty, "control_tick": safety.control_tick,
        "mode": safety.mode, "restart_margin": safety.restart_margin, "restart_delay": safety.restart_delay,
    }


def speed_figures(pieces: list[Piece], timeline: Timeline, period: float, arm: str = "") -> dict[str, Any]:
    """How the collision agent dealt with one arm: ``slowed_s``, the time it moved below its
    nominal speed; ``stopped_s``, the time it braked or held; ``restarts``, the times it went
    on with a person still in the cell [s, s, count]."""
    slowed = sum(p.n for p in pieces if p.override < 1.0 and p.action not in (BRAKE, HOLD))
    stopped = sum(p.n for p in pieces if p.action in (BRAKE, HOLD) and p.agent == "collision")
    restarts = sum(1 for e in timeline.events if e.kind is EventKind.RESUME and e.detail.get("restart")
                   and e.detail.get("arm", "") == arm)
    return {"slowed_s": round(slowed * period, 9), "stopped_s": round(stopped * period, 9), "restarts": restarts}


@dataclass(frozen=True)
class SimResult:
    """How a simulated task went."""

    done: bool
    reason: str
    """Why it ended: "no piece left", "time limit ...", ..."""
    total_s: float
    table: TableState
    packed: int
    timeline: Timeline
    actions: list[dict[str, Any]]
    preemptions: int
    intrusions: list[Intrusion]
    separation: Separation
    ssm: dict[str, Any]
    pieces: list[Piece] = field(repr=False)
    joint_names: tuple[str, ...]
    period: float

    @property
    def human_events(self) -> int:
        """People who came into the cell during the task."""
        return sum(1 for i in self.intrusions if i.t0 <= self.total_s)

    def to_json(self) -> dict[str, Any]:
        """The ``lvibra simulate --json`` document (SI units)."""
        s = self.separation
        return {
            "done": self.done,
            "reason": self.reason,
            "total_s": self.total_s,
            "table": str(self.table),
            "packed": self.packed,
            "actions": self.actions,
            "preemptions": self.preemptions,
            "human_events": self.human_events,
            "min_separation_moving_m": s.distance,
            "protective_distance_m": s.protective,
            "min_separation_braking_m": None if math.isinf(s.braking) else s.braking,
            **speed_figures(self.pieces, self.timeline, self.period),
            "ssm": self.ssm,
        }

    def trajectory(self) -> Trajectory:
        """The executed joint trajectory, sampled every motion period, with a span for every
        job stretch, brake and hold."""
        builder = TrajectoryBuilder(self.joint_names, self.period, self.pieces[0].k0 if self.pieces else 0)
        for piece in self.pieces:
            piece.add_to(builder, self.period)
        return builder.build()
