"""TeamResult: how a simulated task of several arms went, its JSON summary and every arm's
executed trajectory on one time base."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from lvibra.cell.table import TableState
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder
from lvibra.sim.human import Intrusion
from lvibra.sim.monitor import Separation
from lvibra.sim.piece import Piece
from lvibra.sim.result import speed_figures
from lvibra.sim.team_scene import TeamScene
from lvibra.sim.timeline import Timeline
from lvibra.task.play import paths_dict


@dataclass(frozen=True)
class ArmSeparation:
    """The closest any two arms came, measured at every control tick with one in motion."""

    distance: float = math.inf
    """[m]"""
    t: float | None = None
    """When [s]."""
    ticks: int = 0
    """Control ticks measured."""


@dataclass(frozen=True)
class TeamResult:
    """How a simulated task of several arms went."""

    arms: tuple[str, ...]
    done: bool
    reason: str
    total_s: float
    """The makespan when done (the last piece packed), else when it stopped [s]."""
    end_s: float
    """When every arm stood still again [s]."""
    table: TableState
    packed: tuple[int, ...]
    timeline: Timeline
    actions: list[dict[str, Any]]
    preemptions: int
    intrusions: list[Intrusion]
    separation: tuple[Separation, ...]
    arm_separation: ArmSeparation
    held_by_two: int
    """Decisions at which one cell was held by two arms (the rules make it 0)."""
    ssm: dict[str, Any]
    pieces: tuple[list[Piece], ...] = field(repr=False)
    scene: TeamScene = field(repr=False)

    @property
    def human_events(self) -> int:
        """People who came into the cell during the task."""
        return sum(1 for i in self.intrusions if i.t0 <= self.total_s)

    def to_json(self) -> dict[str, Any]:
        """The ``lvibra simulate --cell <cell of several arms> --json`` document (SI units)."""
        moving = [s for s in self.separation if s.distance is not None]
        closest = min(moving, key=lambda s: s.margin) if moving else Separation()
        braking = min(s.braking for s in self.separation)
        a = self.arm_separation
        speed = {arm: speed_figures(self.pieces[k], self.timeline, self.scene.team.period, arm)
                 for k, arm in enumerate(self.arms)}
        return {
            "done": self.done, "reason": self.reason, "total_s": self.total_s, "end_s": self.end_s,
            "table": str(self.table), "packed": dict(zip(self.arms, self.packed)), "actions": self.actions,
            "preemptions": self.preemptions, "human_events": self.human_events,
            "min_separation_moving_m": closest.distance, "protective_distance_m": closest.protective,
            "min_separation_braking_m": None if math.isinf(braking) else braking,
            "min_arm_separation_m": None if math.isinf(a.distance) else a.distance, "arm_separation_t": a.t,
            **{key: {arm: figures[key] for arm, figures in speed.items()} for key in ("slowed_s", "stopped_s", "restarts")},
            "ssm": self.ssm,
        }

    def trajectories(self) -> tuple[Trajectory, ...]:
        """Each arm's executed joint trajectory on one time base, from 0 to :attr:`end_s`,
        sampled every motion period: its jobs, brakes and holds, and standing where it waits."""
        team = self.scene.team
        period, end = team.period, round(self.end_s / team.period)
        out = []
        for k in range(team.n_arms):
            model = team.models[k]
            builder = TrajectoryBuilder(model.joint_names, period)
            q, here, tick = model.location_q[team.layout.home_location], "home", 0
            for piece in self.pieces[k]:
                if piece.k0 > tick:
                    builder.hold(q, piece.k0 - tick, "wait", "wait", here, here, merge=True)
                piece.add_to(builder, period)
                q, here, tick = piece.state(piece.n * period)[0], piece.end, piece.k0 + piece.n
            if end > tick:
                builder.hold(q, end - tick, "wait", "wait", here, here, merge=True)
            out.append(builder.build())
        return tuple(out)

    def export_dict(self) -> dict[str, Any]:
        """The trajectory JSON (:func:`lvibra.task.play.paths_dict`) of what every arm
        executed."""
        return paths_dict(self.scene.team, self.trajectories())
