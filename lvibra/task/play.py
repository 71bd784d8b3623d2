"""Plays of the game (:mod:`lvibra.task.game`) and what they leave: who did what when
(:class:`Plan`, also the plan of the one-arm cell that :mod:`lvibra.learning.plan` executes),
each arm's sampled trajectory, and the trajectory JSON.

:func:`run` plays a :data:`Chooser` (a rule, a policy, a search's decisions) from a start table;
:func:`record` replays recorded decisions through the game into a plan.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from lvibra.cell.layout import HOME, ActionKind
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder
from lvibra.task.game import GameState, Team


class Arms(Protocol):
    """The arms of a cell, in order: their names and motion models, on one sampling period."""

    @property
    def names(self) -> tuple[str, ...]: ...

    @property
    def models(self) -> Sequence[MotionModel]: ...

    @property
    def period(self) -> float: ...


Chooser = Callable[[Team, GameState, int, np.ndarray], int]
"""A rule or policy: (team, state, arm whose turn it is, its action mask) -> action."""


@dataclass(frozen=True)
class PlanStep:
    """One action of one arm in a plan, and when it ran."""

    arm: str
    """The arm's name ("" on a one-arm cell, whose plan names no arm)."""
    action: str
    """``move``, ``assemble``, ``clean`` or ``wait`` (a one-arm plan's failed assemble is an
    assemble whose primitive says so; the game of several arms offers none)."""
    cell: str
    """The cell moved to or acted on; for a wait, where the arm waits."""
    t0: float
    """Start [s] from the start of the task."""
    t1: float
    """End [s]."""
    duration_s: float
    """How long it ran [s]: the motion model's duration (t1 - t0 up to the rounding of either)."""
    primitive: Primitive | None = field(default=None, compare=False, repr=False)
    """The motion that executes it (None for a wait)."""
    table_after: TableState | None = field(default=None, compare=False, repr=False)
    """One arm: the table once it is done (None where the arms' actions overlap)."""

    def to_dict(self) -> dict[str, object]:
        """The ``plan --json`` entry: ``{"action", "cell", "duration_s"}`` of the one arm, ``{"arm",
        "action", "cell", "t0", "t1"}`` of one of several."""
        if not self.arm:
            return {"action": self.action, "cell": self.cell, "duration_s": self.duration_s}
        return {"arm": self.arm, "action": self.action, "cell": self.cell, "t0": self.t0, "t1": self.t1}


@dataclass(frozen=True)
class Plan:
    """A whole task from a start table, every arm starting at home."""

    start: TableState
    steps: tuple[PlanStep, ...]
    """Every action in the order the arms began them."""
    done: bool
    """True when no piece is left at the end."""
    total_s: float
    """The task's time [s]: when the last piece is packed (when the plan stops, if not done)."""
    solver: str
    reason: str = ""
    """Why the plan stops before the task is done ("" when it is done)."""
    lower_bound_s: float | None = None
    """A search within a budget (:func:`~lvibra.learning.solvers.team_anytime.anytime`): the
    proven lower bound on the minimum makespan [s] (None for every other plan)."""
    optimal: bool | None = None
    """A search within a budget: True when its bound meets ``total_s``, the plan then proven a
    minimum (None for every other plan)."""

    def to_dict(self) -> dict[str, object]:
        """The ``plan --json`` output (with ``lower_bound_s`` and ``optimal`` for a search within
        a budget)."""
        out: dict[str, object] = {"done": self.done, "total_s": self.total_s}
        if self.optimal is not None:
            out["lower_bound_s"], out["optimal"] = self.lower_bound_s, self.optimal
        out["actions"] = [s.to_dict() for s in self.steps]
        if self.reason:
            out["reason"] = self.reason
        return out

    def trajectory(self, model: MotionModel) -> Trajectory:
        """The one arm's whole executed joint trajectory, its motions one after the other (the
        arms of a plan of several: :func:`trajectories`)."""
        if any(s.arm for s in self.steps):
            raise LvibraError("a plan of several arms has a trajectory per arm: use lvibra.task.play.trajectories")
        return model.trajectory([s.primitive for s in self.steps if s.primitive is not None])


def trajectories(team: Team, plan: Plan) -> tuple[Trajectory, ...]:
    """Each arm's sampled joint trajectory on one time base, from 0 to the plan's end (the
    makespan, or the last activity's end if later): its motions, and holds while it waits or
    stands."""
    period = team.period
    end = max([round(a.t1 / period) for a in plan.steps] + [round(plan.total_s / period)])
    out = []
    for k, name in enumerate(team.names):
        model = team.models[k]
        builder = TrajectoryBuilder(model.joint_names, period)
        q, here, tick = model.location_q[team.layout.home_location], HOME, 0
        for action in (a for a in plan.steps if a.arm == name and a.primitive is not None):
            primitive = action.primitive
            assert primitive is not None
            start = round(action.t0 / period)
            if start > tick:
                builder.hold(q, start - tick, "wait", "wait", here, here, merge=True)
            part = model.trajectory([primitive])
            builder.add(part.q, part.qd, part.qdd, primitive.label, primitive.action, primitive.start, primitive.end)
            q, here, tick = primitive.q_end, primitive.end, start + len(part.t) - 1
        if end > tick:
            builder.hold(q, end - tick, "wait", "wait", here, here, merge=True)
        out.append(builder.build())
    return tuple(out)


def export_dict(team: Team, plan: Plan) -> dict[str, object]:
    """The trajectory JSON of a plan (:func:`paths_dict`)."""
    return paths_dict(team, trajectories(team, plan))


def paths_dict(arms: Arms, paths: tuple[Trajectory, ...]) -> dict[str, object]:
    """The trajectory JSON of the cell's ``arms`` (a :class:`~lvibra.task.game.Team`, or the
    simulated cell's scene): ``{"dt", "t", "arms": [{"name", "robot_urdf", "base_pose",
    "joint_names", "q", "qd", "qdd"}], "segments": [{"arm", "label", "action", "from", "to",
    "t0", "t1"}]}``, every arm's ``paths`` on one time base; an arm whose path carries its tool
    poses has ``"tool_pose"`` too (as in the one-arm JSON)."""
    names = arms.names
    out, segments = [], []
    for name, model, path in zip(names, arms.models, paths, strict=True):
        out.append({"name": name, "robot_urdf": model.robot_urdf, "base_pose": list(model.base_pose),
                    "joint_names": list(model.joint_names), "q": path.q.tolist(), "qd": path.qd.tolist(),
                    "qdd": path.qdd.tolist()})
        if path.tool is not None:
            out[-1]["tool_pose"] = path.tool.tolist()
        segments += [{"arm": name, **span.to_dict()} for span in path.segments]
    segments.sort(key=lambda s: (s["t0"], names.index(str(s["arm"]))))
    return {"dt": arms.period, "t": paths[0].t.tolist(), "arms": out, "segments": segments}


def record(team: Team, table: TableState, decisions: list[tuple[int, int, int]], done: bool, end: int,
           solver: str, reason: str = "") -> Plan:
    """A Plan from decisions (tick, arm, action) replayed through the game."""
    state = team.start(table)
    now = 0
    rows: list[list[object]] = []
    open_wait: dict[int, list[object]] = {}
    latest: dict[int, list[object]] = {}
    for tick, k, action in decisions:
        while team.turn(state) is None:
            state, dt = team.advance(state)
            now += dt
        state = team.settle(state)
        if now != tick or team.turn(state) != k:
            raise LvibraError("a recorded decision does not replay")  # a bug, not an input error
        for waiter, row in list(open_wait.items()):
            if not state.arms[waiter].waiting:
                row[4] = team.seconds(now)
                del open_wait[waiter]
        arm = state.arms[k]
        layout = team.layout
        if action == team.wait_action:
            last = latest.get(k)
            if last is not None and last[1] == "wait" and last[4] == team.seconds(now):
                open_wait[k] = last  # one wait row for a wait taken up again at once
                state = team.decide(state, k, action)
                continue
            row = [team.names[k], "wait", layout.locations[arm.location], team.seconds(now), None, None]
            open_wait[k] = row
        elif action == team.home_action:
            activity = team.outcome(state, k, action)[0]
            back = team.models[k].moves[layout.home_location][layout.cell_at(arm.location)].reversed()
            row = [team.names[k], str(ActionKind.MOVE), HOME, team.seconds(now),
                   team.seconds(now + team.ticks(k, activity)), back]
        else:
            outcome = layout.apply(arm.location, team.table_of(state), action)
            activity = team.activities.of(arm.location, outcome)
            row = [team.names[k], str(outcome.kind), f"c{outcome.cell}", team.seconds(now),
                   team.seconds(now + team.ticks(k, activity)), team.activities.primitive(team.models[k], activity)]
        latest[k] = row
        rows.append(row)
        state = team.decide(state, k, action)
    for row in open_wait.values():
        row[4] = team.seconds(end)
    steps = tuple(PlanStep(str(r[0]), str(r[1]), str(r[2]), float(r[3]), float(r[4]),  # type: ignore[arg-type]
                           round(float(r[4]) - float(r[3]), 9), r[5]) for r in rows)  # type: ignore[arg-type]
    return Plan(table, steps, done, team.seconds(end), solver, reason)


def run(team: Team, table: TableState, chooser: Chooser, solver: str, max_decisions: int = 0) -> Plan:
    """Play the game from ``table`` with ``chooser`` deciding for every arm."""
    limit = team.decision_limit(max_decisions)
    state = team.start(table)
    now = 0
    decisions: list[tuple[int, int, int]] = []
    while not team.done(state):
        state = team.settle(state)
        k = team.turn(state)
        if k is None:
            state, dt = team.advance(state)
            now += dt
            continue
        reason = team.stop_reason(state, len(decisions), limit)
        if reason:
            return record(team, table, decisions, False, now, solver, reason)
        mask = team.mask(state, k)
        action = chooser(team, state, k, mask)
        if not mask[action]:
            return record(team, table, decisions, False, now, solver,
                          f"{solver} chose {team.action_name(action)} for {team.names[k]}, which it may not do now")
        decisions.append((now, k, action))
        state = team.decide(state, k, action)
    return record(team, table, decisions, True, now, solver)
