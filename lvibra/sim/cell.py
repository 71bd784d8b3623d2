"""The discrete-event simulation of the cell: the society, the arm, people, the clock.

Time is counted in whole motion periods (1 ms by default). The arm executes the steps of the
workers' jobs as Ruckig segments; while it does, the collision-avoidance agent is stepped at
every control tick (10 ms by default, on a global grid) and measures the FCL distance between
the robot's links and the person in the cell, if any. It stops the arm when the distance is
within reach of the protective separation distance S_p before the next tick:

    d - (v_h + v_r_max) * tick <= max(S_p now, S_p at the next tick)

where v_r_max bounds the speed of the robot's points over the tick, so the separation stays
above S_p at every instant between ticks, not only at the ticks. Stopping is rule 2 of the
society: the collision agent requests the manipulator and the holder is preempted. The arm
then brakes with Ruckig along the path it was on (:func:`plan_path_brake`), holds until the
person has gone, and the collision agent releases; the protocol hands the arm back to the
interrupted worker, who replans the rest of its job from where the arm stopped.

People follow :func:`lvibra.sim.human.intrusion_schedule`: they walk up, reach into a cell,
put something down or take it away at the end of the dwell, withdraw and walk away. The camera
agent reads the table when the hand is out of the cell again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import fcl
import numpy as np

from lvibra.cell.grid import Grid
from lvibra.cell.spec import CellSpec
from lvibra.cell.table import Content, TableState
from lvibra.collision.ssm import protective_separation_distance
from lvibra.collision.surface import surface_path_length, surface_speed
from lvibra.collision.world import CollisionWorld
from lvibra.errors import LvibraError, MotionError
from lvibra.kinematics.robot import Robot
from lvibra.cell.layout import Controller
from lvibra.motion.ruckig_adapter import Segment, plan_path_brake, plan_segment
from lvibra.motion.primitive import Step
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder
from lvibra.sim.human import (
    CAPSULES,
    Human,
    Intrusion,
    intrusion_schedule,
    make_intrusion,
)
from lvibra.sim.timeline import HumanTrack, Timeline
from lvibra.society.agents import (
    CameraAgent,
    CellState,
    CollisionAgent,
    ControlAgent,
    Job,
    WorkerAgent,
)
from lvibra.society.authority import CAMERA, MANIPULATOR, fixed_authority
from lvibra.society.messages import Message
from lvibra.society.society import SpecialAgent

TARGET_ABOVE_PART = 0.03
"""A person's fingertips stop this far above the top of a part [m]."""
REACH_CLEARANCE = 0.05
"""A person reaches into a cell only if the hand and arm would keep this far from the arm [m]."""
REACH_SAMPLES = 12
"""Postures of the reach checked against the arm."""
SLACK = 0.002
"""Added to the collision agent's look-ahead [m]: the chord of a point's path between two
ticks is shorter than its arc by far less than this."""
STOP_SAMPLES = 3
"""Configurations along a brake whose chords measure S_s (the stops are short and nearly
straight: the chords fall short of the arcs by far less than SLACK)."""
SPEED_MARGIN = 1.1
"""Bound on how much faster a robot point can move inside a tick than at either end of it."""


@dataclass
class Piece:
    """A stretch of the executed arm motion: a segment of a step, a dwell, a brake or a hold."""

    k0: int
    """Start, in motion periods."""
    n: int
    """Length, in motion periods."""
    agent: str
    action: str
    """The job's action, or ``"brake"`` / ``"hold"``."""
    label: str
    start: str
    end: str
    segment: Segment | None
    q: np.ndarray
    """The configuration held when ``segment`` is None [rad]."""
    protective: dict[int, tuple[float, float, Segment | None]] = field(default_factory=dict, repr=False)
    """(S_p, fastest point speed, the stop from there) at local time steps where the collision
    agent needed them (no stop while the arm is at rest)."""

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at local time ``t`` [s]."""
        if self.segment is None:
            zero = np.zeros_like(self.q)
            return self.q, zero, zero
        return self.segment.at(t)


@dataclass
class Separation:
    """What the collision agent measured while the arm moved near a person."""

    margin: float = math.inf
    """Smallest d - S_p over control ticks with the arm in task motion [m]."""
    distance: float | None = None
    """d at that tick [m]."""
    protective: float | None = None
    """S_p at that tick [m]."""
    braking: float = math.inf
    """Smallest d over ticks with the arm braking [m]."""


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
    ssm: dict[str, float]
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
            "ssm": self.ssm,
        }

    def trajectory(self) -> Trajectory:
        """The executed joint trajectory, sampled every motion period, with a span for every
        job stretch, brake and hold."""
        builder = TrajectoryBuilder(self.joint_names, self.period, self.pieces[0].k0 if self.pieces else 0)
        for piece in self.pieces:
            where = (piece.label, piece.action, piece.start, piece.end)
            if piece.segment is None:
                builder.hold(piece.q, piece.n, *where, merge=True)
            else:
                builder.add(*piece.segment.sample(self.period, piece.n), *where, merge=True)
        return builder.build()


AUTHORITIES = ("fixed", "dynamic")
"""VIBRA's fixed authority structure, L-VIBRA's dynamic one."""


def check_authority(authority: str) -> None:
    """Raise LvibraError unless ``authority`` is one of :data:`AUTHORITIES`."""
    if authority not in AUTHORITIES:
        raise LvibraError(f"--authority {authority!r} is unknown; use {' or '.join(AUTHORITIES)}")


class CellSimulator:
    """Runs tasks in one cell: build it once, then :meth:`run` as many episodes as needed."""

    def __init__(self, spec: CellSpec, model) -> None:
        if (model.rows, model.cols) != (spec.grid.rows, spec.grid.cols):
            raise LvibraError(
                f"the motion model is for a {model.rows}x{model.cols} grid, the cell for "
                f"{spec.grid.rows}x{spec.grid.cols}"
            )
        self.spec = spec
        self.model = model
        self.robot = Robot(spec)
        self.world = CollisionWorld(self.robot, spec)
        self.grid = Grid.from_spec(spec)
        self.period = model.period
        self.tick_k = round(spec.safety.control_tick / self.period)
        top = spec.table.height + spec.grid.part_size[2] + TARGET_ABOVE_PART
        self.targets = np.column_stack([self.grid.centers[:, :2], np.full(self.grid.n_cells, top)])
        self.humans = [Human(spec, y=float(y)) for y in self.targets[:, 1]]
        self.radii = dict(CAPSULES)

    # --- one episode ------------------------------------------------------------------------

    def run(
        self,
        table: TableState,
        authority: str = "fixed",
        policy: Controller | None = None,
        humans_per_min: float | None = None,
        seed: int = 0,
        time_limit_s: float = 600.0,
        intrusions: list[Intrusion] | None = None,
    ) -> SimResult:
        """Run the society on ``table`` from home until no piece is left or ``time_limit_s``.

        People come at ``humans_per_min`` (default: the cell file's rate), seeded by
        ``seed``; or exactly the visits in ``intrusions`` (see :meth:`visit`)."""
        check_authority(authority)
        if authority == "dynamic" and policy is None:
            raise LvibraError("dynamic authority needs a policy (state -> action)")
        if len(table.cells) != self.model.n_cells:
            raise LvibraError(
                f"the table has {len(table.cells)} cells but the grid has {self.model.n_cells} "
                f"({self.model.rows}x{self.model.cols})"
            )
        if time_limit_s <= 0:
            raise LvibraError(f"time limit {time_limit_s} s must be > 0")
        rate = self.spec.humans.rate_per_min if humans_per_min is None else humans_per_min
        if intrusions is None:
            intrusions = intrusion_schedule(self.spec, rate, time_limit_s, self.targets, np.random.default_rng(seed))
        elif any(b.t0 < a.t1 for a, b in zip(intrusions, intrusions[1:], strict=False)):
            raise LvibraError("visits must come one after another: each starts after the previous one has left")
        return _Episode(self, table, authority, policy, list(intrusions), time_limit_s).run()

    def visit(self, t0: float, cell: int, deed: str) -> Intrusion:
        """A person who starts walking in at ``t0`` [s] to ``cell`` and does ``deed`` there
        (``"P"``, ``"T"``, ``"PT"`` or ``"remove"``)."""
        if not 0 <= cell < self.grid.n_cells:
            raise LvibraError(f"cell {cell} is not on the {self.grid.rows}x{self.grid.cols} grid")
        return make_intrusion(self.spec, t0, cell, self.targets[cell], deed)


class _Episode:
    """The state of one simulated task."""

    def __init__(self, sim: CellSimulator, table: TableState, authority: str, policy, intrusions: list[Intrusion],
                 time_limit_s: float) -> None:
        self.sim = sim
        self.period = sim.period
        self.tick_k = sim.tick_k
        self.limit_k = round(time_limit_s / self.period)
        model = sim.model
        self.intrusions = intrusions
        self.k = 0
        self.timeline = Timeline()
        self.cell = CellState(model, 0, table, model.location_q[0].copy())
        special = SpecialAgent(fixed_authority(), {MANIPULATOR: True, CAMERA: False})
        self.special = special
        dynamic = authority == "dynamic"
        self.workers = {
            "cleaning": WorkerAgent("cleaning", self.cell, self.timeline, dynamic),
            "assembly": WorkerAgent("assembly", self.cell, self.timeline, dynamic),
        }
        self.camera = CameraAgent(self.cell, self.timeline)
        self.collision = CollisionAgent(self.cell, self.timeline)
        for agent in (*self.workers.values(), self.camera, self.collision):
            special.add(agent)
        self.control = None
        if dynamic:
            self.control = ControlAgent(self.cell, policy)
            special.add(self.control)
        society = special.society
        assert society is not None
        self.society = society
        society.on_deliver = self._log_message
        self.pieces: list[Piece] = []
        self.preemptions = 0
        self.separation = Separation()
        self.next_intrusion = 0
        self.active: Intrusion | None = None
        self.active_phase = 0
        self._postures: dict[tuple[float, int], dict[str, tuple[np.ndarray, np.ndarray]]] = {}

    # --- bookkeeping ------------------------------------------------------------------------

    def _now(self, k: int | None = None) -> float:
        return round((self.k if k is None else k) * self.period, 9)

    def _set_time(self, k: int) -> None:
        self.k = k
        self.cell.now = self._now(k)
        self.society.now = self.cell.now

    def _log_message(self, message: Message) -> None:
        detail: dict[str, Any] = {"message": message.kind.value, "from": message.sender, "to": message.receiver}
        if message.resource:
            detail["resource"] = message.resource
        self.timeline.add(self.cell.now, "message", **detail)

    # --- the task ---------------------------------------------------------------------------

    def run(self) -> SimResult:
        society = self.society
        self.camera.look()
        society.deliver()
        reason = "no piece left"
        while not self.cell.table.done:
            if self.k >= self.limit_k:
                reason = f"time limit {self._now(self.limit_k):g} s reached with pieces left"
                break
            self._set_time(self.k)
            if self.control is not None:
                self.control.decide()
                society.deliver()
            # Everyone with work asks at the same instant; the protocol settles who holds it.
            for worker in (self.workers["assembly"], self.workers["cleaning"]):
                worker.want_arm()
            society.deliver()
            holder = society.protocol.holder(MANIPULATOR)
            if holder is None:
                reason = "no agent has work it can do, yet pieces are left"
                break
            worker = self.workers[holder]
            seen = worker.world.facts.get("table")
            for job in worker.plan_jobs():
                if job.action != "move" and worker.world.facts.get("table") != seen \
                        and not worker.still_wanted(job.cell):
                    break  # the camera showed the cell changed during the move: decide again
                self._execute(job, worker)
            worker.report()
            society.deliver()
        self._finish_humans()
        actions = [
            {"agent": e.agent, "action": e.detail["action"], "cell": e.detail["cell"],
             "t0": e.detail["t0"], "t1": e.t}
            for e in self.timeline.events if e.kind == "action_end"
        ]
        total = self._now()
        self.special.destroy()
        spec = self.sim.spec.safety
        ssm = {
            "v_h": spec.human_speed, "T_r": spec.reaction_time, "T_s": spec.stopping_time,
            "C": spec.intrusion_distance, "Z_d": spec.human_position_uncertainty,
            "Z_r": spec.robot_position_uncertainty, "control_tick": spec.control_tick,
        }
        return SimResult(
            self.cell.table.done, reason, total, self.cell.table, self.cell.packed, self.timeline, actions,
            self.preemptions, self.intrusions, self.separation, ssm, self.pieces,
            self.sim.model.joint_names, self.period,
        )

    def _execute(self, job: Job, worker: WorkerAgent) -> None:
        """Run ``job``'s steps on the arm; apply their effects on the table."""
        t0 = self.cell.now
        self.timeline.add(t0, "action_start", worker.name, action=job.action, cell=f"c{job.cell}")
        i = 0
        while i < len(job.steps):
            step = job.steps[i]
            q_stop = self._play(step, job)
            if q_stop is not None:
                # Preempted: the rest of the step from where the arm stopped (timed anew from
                # rest; a dwell starts over), then the remaining steps. A person never reaches
                # into the cell the arm works at, so the job's own cell has not changed; what the
                # gripper finds there is checked when it closes.
                rest = []
                if not np.allclose(q_stop, step.q1, atol=1e-12):
                    segment = plan_segment(q_stop, step.q1, self.sim.model.limits, self.period, job.label)
                    rest = [Step(step.label, q_stop, step.q1, segment.duration, segment=segment)]
                if step.dwell:
                    rest = [step]
                job.steps[i:] = rest + job.steps[i + 1:]
                self.timeline.add(self.cell.now, "replan", worker.name, job=job.label, steps=len(job.steps) - i)
                continue
            self._effect(job, step)
            if job.failed and step.label == "grasp":
                job.steps[i + 2:] = []  # the lift back to the approach pose, then nothing more
                job.end, job.end_location = f"c{job.cell}", job.cell + 1
            i += 1
        action = "assemble_fail" if job.failed else job.action
        self.cell.location = job.end_location
        self.timeline.add(self.cell.now, "action_end", worker.name, action=action, cell=f"c{job.cell}",
                          t0=t0, duration_s=round(self.cell.now - t0, 9))

    def _effect(self, job: Job, step: Step) -> None:
        """What a finished step changes on the table."""
        cells = list(self.cell.table.cells)
        c = job.cell
        if job.action == "assemble" and step.label == "grasp":
            if cells[c] == Content.PIECE:
                cells[c] = Content.EMPTY
            else:
                job.failed = True  # the gripper closed on nothing (or on a dirty piece)
        elif job.action == "assemble" and step.label == "release" and not job.failed:
            self.cell.packed += 1
        elif job.action == "clean" and step is job.steps[-1]:
            cells[c] = Content(int(cells[c]) & ~int(Content.TRASH))
        self.cell.table = replace(self.cell.table, cells=tuple(cells))

    # --- the arm and the collision agent ------------------------------------------------------

    def _play(self, step: Step, job: Job) -> np.ndarray | None:
        """Execute one step from rest; None when it finished, else where the arm stopped."""
        model = self.sim.model
        segment = model.segment(step)
        n = round((step.duration if segment is None else segment.duration) / self.period)
        k0 = self.k
        piece = Piece(k0, n, job.agent, job.action, job.label, job.start, job.end, segment, step.q0)
        # The tick at the start (the arm at rest) and every tick inside the step.
        for kt in [k0, *range(self._next_tick(k0), k0 + n, self.tick_k)]:
            self._set_time(kt)
            self._people(kt)
            t = (kt - k0) * self.period
            self.cell.q = piece.state(t)[0]
            if self._stop_needed(piece, t):
                piece.n = kt - k0
                if piece.n:
                    self.pieces.append(piece)
                return self._stop(piece, t, job)
        self.cell.q = step.q1
        self.pieces.append(piece)
        self._set_time(k0 + n)
        return None

    def _human_body(self, k: int) -> fcl.DynamicAABBTreeCollisionManager | None:
        """The person in the cell at time step ``k`` as a broadphase group, or None."""
        if self.active is None:
            return None
        return self.sim.humans[self.active.cell].body(self._posture(self.active, k))

    def _posture(self, intrusion: Intrusion, k: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        key = (intrusion.t0, k)
        if key not in self._postures:
            self._postures[key] = self.sim.humans[intrusion.cell].posture(intrusion, k * self.period)
        return self._postures[key]

    def _distance(self, q: np.ndarray, body: fcl.DynamicAABBTreeCollisionManager) -> float:
        """FCL distance [m] between the robot's links at ``q`` and the person's capsules."""
        return self.sim.world.distance_to_group(q, body)

    def _protective(self, piece: Piece, t: float) -> tuple[float, float, Segment | None]:
        """(S_p, fastest point speed, the stop) of the arm in ``piece`` at local time ``t``
        [s]; the look-ahead of one tick is the value of the next, and the stop is the brake the
        arm makes if stopped there, so each is computed once."""
        k = round(t / self.period)
        if k not in piece.protective:
            piece.protective[k] = self._protective_at(piece, t)
        return piece.protective[k]

    def _protective_at(self, piece: Piece, t: float) -> tuple[float, float, Segment | None]:
        q, qd, qdd = piece.state(t)
        safety = self.sim.spec.safety
        if piece.segment is None or not np.any(qd) and not np.any(qdd):
            return protective_separation_distance(safety, 0.0, 0.0), 0.0, None
        v_r = surface_speed(self.sim.world, q, qd)
        brake = self._brake(piece, t)
        s_now = piece.segment.path_state(t)[0]
        s_end = brake.path_state(brake.duration)[0]
        q0, d = piece.segment.line  # type: ignore[misc]
        stopping = surface_path_length(self.sim.world, [q0 + s * d for s in np.linspace(s_now, s_end, STOP_SAMPLES)])
        # T_s is the cell file's stopping time, or this stop's own when it takes longer.
        t_s = max(safety.stopping_time, brake.duration)
        return protective_separation_distance(safety, v_r, stopping, t_s), v_r, brake

    def _stop_needed(self, piece: Piece, t: float) -> bool:
        """The collision agent at a control tick: must the arm stop now?"""
        body = self._human_body(self.k)
        if body is None:
            return False
        d = self._distance(piece.state(t)[0], body)
        moving = piece.segment is not None and 0.0 < t < piece.segment.duration
        sp, v, _ = self._protective(piece, t)
        tick = self.tick_k * self.period
        # S_p and the robot speed over the coming tick: a dwell stays as it is; a segment (also
        # one about to start from rest) is looked up where it will be at the next tick.
        if piece.segment is None:
            sp_next, v_next = sp, v
        else:
            sp_next, v_next, _ = self._protective(piece, min(t + tick, piece.segment.duration))
        look = (self.sim.spec.safety.human_speed + SPEED_MARGIN * max(v, v_next)) * tick + SLACK
        threshold = max(sp, sp_next) + look
        if moving and d - sp < self.separation.margin:
            self.separation.margin, self.separation.distance, self.separation.protective = d - sp, d, sp
        if d > threshold:
            return False
        self.collision.stop(d, sp)
        self.society.deliver()
        self.preemptions += 1
        self.timeline.add(self.cell.now, "brake", "collision", separation_m=d, protective_m=sp, moving=moving)
        return True

    def _stop(self, piece: Piece, t: float, job: Job) -> np.ndarray:
        """Brake the arm on its path from local time ``t`` of ``piece``, hold until the person
        has gone, hand the arm back. Returns the configuration it stopped at."""
        q = piece.state(t)[0]
        brake = self._protective(piece, t)[2]
        if brake is not None:
            rest = Piece(self.k, round(brake.duration / self.period), "collision", "brake", f"brake: {job.label}",
                         job.start, job.end, brake, q)
            k_end = self.k + rest.n
            for kt in range(self._next_tick(self.k), k_end, self.tick_k):
                self._set_time(kt)
                self._people(kt)
                body = self._human_body(kt)
                if body is not None:
                    qb, _, _ = rest.state((kt - rest.k0) * self.period)
                    self.separation.braking = min(self.separation.braking, self._distance(qb, body))
            self.pieces.append(rest)
            q = rest.state(rest.n * self.period)[0]
            self._set_time(k_end)
        self.cell.q = q
        # Hold until the person has gone.
        k_hold = self.k
        while self.active is not None:
            k_next = self._next_tick(self.k)
            self._set_time(k_next)
            self._people(k_next)
        if self.k > k_hold:
            self.pieces.append(Piece(k_hold, self.k - k_hold, "collision", "hold", f"hold: {job.label}",
                                     job.start, job.end, None, q))
        self.timeline.add(self.cell.now, "resume", "collision")
        self.collision.clear()
        self.society.deliver()
        return q

    def _brake(self, piece: Piece, t: float) -> Segment:
        """The stop of ``piece`` from local time ``t``: Ruckig's fastest stop on the path, or
        the rest of the planned segment where that one is the shorter stop (it ends at rest at
        the end of the line; near there Ruckig's stop would overshoot the line's end, or finds
        no profile when the planned deceleration is already at its limits)."""
        assert piece.segment is not None
        try:
            brake = plan_path_brake(piece.segment, t, self.period)
        except MotionError:
            return piece.segment.tail(t)
        if brake.path_state(brake.duration)[0] > 1.0:
            return piece.segment.tail(t)
        return brake

    def _next_tick(self, k: int) -> int:
        """The first control tick after time step ``k``."""
        return (k // self.tick_k + 1) * self.tick_k

    def _arriving(self, k: int) -> bool:
        nxt = self.next_intrusion
        return nxt < len(self.intrusions) and self.intrusions[nxt].t0 <= k * self.period + 1e-9

    # --- people -------------------------------------------------------------------------------

    def _people(self, k: int) -> None:
        """Advance the people to time step ``k``: arrivals, reaches, deeds, departures."""
        t = k * self.period + 1e-9
        while True:
            if self.active is None:
                if not self._arriving(k):
                    return
                self.active = self.intrusions[self.next_intrusion]
                self.active_phase = 0
                self.timeline.add(self._now(k), "human_enter", "human", id=self.next_intrusion,
                                  cell=f"c{self.active.cell}", deed=self.active.deed)
                continue
            h, phase = self.active, self.active_phase
            if phase == 0 and t >= h.t_arrive:
                # Seeing the arm at the cell, or in the way, the person keeps the hand back.
                if not self._reach_is_clear(h):
                    h = replace(h, reaches=False)
                    self.intrusions[self.next_intrusion] = h
                    self.active = h
                self.timeline.add(self._now(k), "human_reach", "human", id=self.next_intrusion,
                                  cell=f"c{h.cell}", reaches=h.reaches)
            elif phase == 1 and t >= h.t_deed:
                if h.reaches:
                    self._deed(h)
            elif phase == 2 and t >= h.t_withdrawn:
                self.camera.look()
                self.society.deliver()
            elif phase == 3 and t >= h.t1:
                self.timeline.add(self._now(k), "human_leave", "human", id=self.next_intrusion)
                self.active = None
                self.next_intrusion += 1
                continue
            else:
                return
            self.active_phase += 1

    def _reach_is_clear(self, h: Intrusion) -> bool:
        """Would the reach keep clear of the arm where it is now, and is the arm off the cell?"""
        tool = self.sim.robot.tool_pose(self.cell.q).translation
        if np.linalg.norm(tool[:2] - self.sim.targets[h.cell][:2]) < self.sim.spec.grid.pitch:
            return False
        human = self.sim.humans[h.cell]
        for t in np.linspace(h.t_arrive, h.t_arrive + h.reach_s, REACH_SAMPLES):
            if self._distance(self.cell.q, human.body(human.posture(h, float(t)))) < REACH_CLEARANCE:
                return False
        return True

    def _deed(self, h: Intrusion) -> None:
        cells = list(self.cell.table.cells)
        before = cells[h.cell]
        if h.deed == "remove":
            cells[h.cell] = Content.EMPTY
        else:
            cells[h.cell] = Content(int(before) | int(Content[{"P": "PIECE", "T": "TRASH", "PT": "PIECE_TRASH"}[h.deed]]))
        self.cell.table = replace(self.cell.table, cells=tuple(cells))
        self.timeline.add(self.cell.now, "human_deed", "human", id=self.next_intrusion, cell=f"c{h.cell}",
                          deed=h.deed, before=before.name, after=cells[h.cell].name)

    def _finish_humans(self) -> None:
        """Record the capsules of every person who came in before the end, at every tick."""
        end = self.k
        for i, h in enumerate(self.intrusions):
            k0 = round(h.t0 / self.period)
            if k0 > end:
                break
            track = HumanTrack(i)
            for k in range(k0, min(round(h.t1 / self.period), end) + 1, self.tick_k):
                track.add(self._now(k), self._posture(h, k), self.sim.radii)
            self.timeline.humans.append(track)
