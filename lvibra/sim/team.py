"""Several arms in one simulated cell: the society runs them on one clock while people come in.

Each arm is a manipulator resource (``manipulator.<arm>``) with its own assembly and cleaning
agents and a control agent that plays the game of the arms (:mod:`lvibra.task.game`): when its
arm is free it reads the table from the shared camera and where every arm is and what it is
doing, and chooses the next activity with a rule or a learned policy; the worker whose work
that is takes the arm, the arm executes the activity, the worker tells everyone the table and
gives the arm back. Moving home (out of the others' way) is the control agent's own job.

The arms' motions interleave on the shared clock (:class:`~lvibra.sim.arm.Wake`). At every
control tick the collision agent watches the person in the cell against each moving arm, as in
a single-arm cell, and stops only the arm that is too close; and it measures the distance
between every two arms (:attr:`TeamResult.arm_separation`: the closest any two came). What
keeps the arms apart is the game's conflict rule: an activity starts only if its swept volume
cannot touch another arm's current activity nor that arm standing where it ends. An arm the
collision agent stopped stays inside its activity's sweep (it brakes on its path, then
finishes that path), so it is never in another arm's way, and no other arm starts anything its
sweep could touch until the stopped activity is over. Should two arms ever come closer than
:data:`ARM_STOP` all the same, the collision agent takes every arm (a protective stop), the
arms brake and the episode ends, saying so.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from lvibra.cell.layout import ActionKind
from lvibra.cell.spec import cell_reference
from lvibra.cell.table import Content, TableState
from lvibra.errors import ParameterError
from lvibra.sim.arm import Arm, Motion, Wake
from lvibra.sim.clock import Clock, TimeLimitReached
from lvibra.sim.human import Intrusion, intrusion_schedule
from lvibra.sim.monitor import Monitor, restart_rule
from lvibra.sim.people import People
from lvibra.sim.piece import HOLD, Job, Piece
from lvibra.sim.result import ssm_parameters
from lvibra.sim.team_result import ArmSeparation, TeamResult
from lvibra.sim.team_scene import TeamScene
from lvibra.sim.timeline import ArmTrack, EventKind, Timeline
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import CAMERA, manipulator_of, team_authority
from lvibra.society.camera import CameraAgent
from lvibra.society.cell import ArmCell, CellState
from lvibra.society.collision import CollisionAgent, Order, Proximity
from lvibra.society.messages import Kind, Message
from lvibra.society.society import SpecialAgent
from lvibra.society.workers import Work, WorkerAgent
from lvibra.task.game import ArmState, GameState
from lvibra.task.play import Chooser

ARM_STOP = 0.005
"""Two arms closer than this [m] at a control tick: the collision agent's protective stop. The
conflict table keeps them at least its clearance (0.01 m) apart, so this never fires in a cell
whose conflicts were computed for it."""

@dataclass
class _Doing:
    """An arm's current activity as the game sees it, and its execution."""

    motion: Motion
    wake: Wake
    job: Job
    state: ArmState
    """The activity in the game's terms (``left`` counts down from its nominal duration)."""
    end_k: int
    """When it would end undisturbed [time steps]."""


class _ArmWatch:
    """What arm ``k`` meets at a control tick (:class:`~lvibra.sim.arm.Surroundings`)."""

    def __init__(self, episode: TeamEpisode, k: int) -> None:
        self.episode, self.k = episode, k
        self.manipulator = manipulator_of(episode.team.names[k])

    def watch(self) -> Order | None:
        episode = self.episode
        if episode.protective is not None:  # every arm stops where it is
            return Order(Proximity(episode.protective[0], ARM_STOP, ARM_STOP, True), 0.0)
        order = episode.collision.watch(self.manipulator)
        if order is not None and order.stop:
            episode.society.deliver()
        return order

    def braking(self, piece: Piece, t: float) -> None:
        self.episode.monitors[self.k].record_braking(piece, t)

    def still(self, k: int) -> int:
        """None: the arms' wakes interleave on one clock, every tick of each."""
        return 0

    def diverts(self, job: Job) -> bool:
        """Two arms never give a move up on the way: their moves are reserved against each
        other's in the conflict table, and a move from off the path has no entry there."""
        return False

    def hold(self) -> bool:
        episode = self.episode
        if episode.protective is not None or episode.collision.hold(self.manipulator):
            return True
        episode.timeline.add(episode.clock.now(), EventKind.RESUME, "collision", arm=episode.team.names[self.k],
                             restart=episode.people.present())
        episode.society.deliver()
        return False


class TeamEpisode:
    """The state of one simulated task of several arms; :meth:`run` it once."""

    def __init__(self, scene: TeamScene, table: TableState, chooser: Chooser, visits: list[Intrusion],
                 time_limit_s: float) -> None:
        team = self.team = scene.team
        self.scene, self.chooser = scene, chooser
        self.timeline = Timeline()
        layout, names = team.layout, team.names
        first = team.models[0]
        self.board = CellState(layout, first.move_s, layout.home_location, table)
        """The table everyone sees and changes."""
        self.cells = [ArmCell(layout, m.move_s, layout.home_location, self.board) for m in team.models]
        resources = {manipulator_of(n): True for n in names} | {CAMERA: False}
        self.special = SpecialAgent(team_authority(names), resources)
        self.society = self.special.society
        self.clock = Clock(first.period, scene.scenes[0].tick_k, self.society,
                           round(time_limit_s / first.period))
        self.arms = [Arm(team.models[k], self.cells[k], self.clock, self.timeline, _ArmWatch(self, k), names[k])
                     for k in range(team.n_arms)]
        self.people = People(scene.scenes[0], visits, self.board, list(zip(scene.scenes, self.arms, strict=True)),
                             self.clock, self.timeline, self._camera_look)
        self.monitors = [Monitor(scene.scenes[k], self.arms[k], self.people, self.clock) for k in range(team.n_arms)]
        self.workers = {f"{role}.{n}": WorkerAgent(f"{role}.{n}", self.cells[k], True, manipulator_of(n), action)
                        for k, n in enumerate(names)
                        for role, action in (("cleaning", ActionKind.CLEAN), ("assembly", ActionKind.ASSEMBLE))}
        self.controls = [_Control(f"control.{n}") for n in names]
        self.camera = CameraAgent(self.board)
        self.collision = CollisionAgent({manipulator_of(n): m.measure for n, m in zip(names, self.monitors)},
                                        self.people.present,
                                        {manipulator_of(n): m.clearance for n, m in zip(names, self.monitors)},
                                        restart_rule(scene.scenes[0].spec.safety))
        for agent in (*self.workers.values(), *self.controls, self.camera, self.collision):
            self.special.add(agent)
        self.society.on_deliver = self._record
        self.doing: list[_Doing | None] = [None] * team.n_arms
        self.waiting = [False] * team.n_arms
        self.protective: tuple[float, float] | None = None
        """The arm-arm distance [m] that made the collision agent stop every arm and when [s],
        if it did."""
        self.arm_separation = ArmSeparation()
        self.held_by_two = 0
        self.decisions = 0
        """Decisions taken (waits count)."""
        self.decision_limit = team.decision_limit()
        """The most decisions a task may take (as in the game)."""
        self.stopped = ""
        """Why no more decisions are taken, once play cannot go on."""
        self._measured_k = -1
        self._measured: tuple[list[np.ndarray], float] | None = None
        """The arms' configurations at the last tick measured and their distance [m]."""

    def _record(self, message: Message) -> None:
        self.timeline.record(self.clock.now(), message, message.receiver in self.society.enabled)

    def _camera_look(self) -> None:
        self.camera.look()
        self.society.deliver()

    # --- the loop ---------------------------------------------------------------------------

    def run(self) -> TeamResult:
        """Run the task from home until no piece is left, nobody can act, a protective stop,
        or the time limit."""
        clock = self.clock
        self._camera_look()
        reason, done_k = "", None
        try:
            while True:
                if done_k is None and self._packed_all():
                    done_k = clock.k
                # Decisions come once everything due at this instant has happened (several arms'
                # activities may end at the same time step, as in the game).
                due = any(d is not None and d.wake.k <= clock.k for d in self.doing)
                if done_k is None and self.protective is None and not self.stopped and not due:
                    self._decide()
                if self.protective is not None and all(d is None or self._stopped(k) for k, d in enumerate(self.doing)):
                    d, t = self.protective
                    reason = f"protective stop: two arms came {d * 1000:.1f} mm close at {t:g} s, all stood by {clock.now():g} s"
                    break
                if all(d is None for d in self.doing):
                    break
                self._step()
        except TimeLimitReached:
            reason = f"time limit {clock.now(clock.limit_k):g} s reached with pieces left"
            self._cut_all()
        done = done_k is not None
        reason = "no piece left" if done else reason or self.stopped
        self.timeline.record_humans(functools.partial(self.people.tracks, clock.k))
        end_s = clock.now()
        self.special.destroy()
        team = self.team
        result = TeamResult(
            team.names, done, reason or "no arm can act, yet pieces are left",
            clock.now(done_k) if done_k is not None else end_s, end_s, self.board.table,
            tuple(arm.packed for arm in self.arms), self.timeline, self._actions(), self.collision.stops,
            self.people.visits, tuple(m.separation for m in self.monitors), self.arm_separation,
            self.held_by_two, ssm_parameters(self.scene.spec.safety), tuple(arm.pieces for arm in self.arms),
            self.scene,
        )
        spec, tick = self.scene.spec, self.scene.spec.safety.control_tick
        self.timeline.cell = {"cell": cell_reference(spec), "rows": spec.grid.rows, "cols": spec.grid.cols,
                              "digest": spec.digest()}
        self.timeline.record_arms(lambda: [ArmTrack.of(name, trajectory, tick)
                                           for name, trajectory in zip(team.names, result.trajectories())])
        return result

    def _packed_all(self) -> bool:
        """No piece is left on the table, and none is on its way to a pack bin."""
        carrying = any(d is not None and d.job.action is ActionKind.ASSEMBLE for d in self.doing)
        return self.board.table.done and not carrying

    def _stopped(self, k: int) -> bool:
        piece = self.arms[k].current
        return piece is not None and piece.action == HOLD

    def _step(self) -> None:
        """Move the cell on to the earliest wake of an arm in motion and resume that arm."""
        k = min((d.wake.k, j) for j, d in enumerate(self.doing) if d is not None)[1]
        doing = self.doing[k]
        assert doing is not None
        self._measure_arms(doing.wake.k)
        self._arrive(doing.wake)
        try:
            doing.wake = next(doing.motion)
        except StopIteration:
            self._ended(k)

    def _arrive(self, wake: Wake) -> None:
        """The cell comes to ``wake``'s time step: at a control tick the people move on."""
        self.clock.set(wake.k)
        if wake.tick:
            self.people.advance(wake.k)

    def _measure_arms(self, k: int) -> None:
        """The arm-arm distance at every control tick up to time step ``k`` not measured yet."""
        tick = self.clock.tick_k
        first = max(self._measured_k + 1, 0)
        for kt in range(-(-first // tick) * tick, k + 1, tick):
            qs = [arm.q_at(kt) for arm in self.arms]
            last = self._measured
            if last is not None and all(np.array_equal(q, before) for q, before in zip(qs, last[0], strict=True)):
                d = last[1]  # no arm has moved since (a fifth of two arms' ticks: waits, holds, stops)
            else:
                d = self.scene.arm_distance(qs)
                self._measured = ([q.copy() for q in qs], d)
            s = self.arm_separation
            self.arm_separation = ArmSeparation(min(s.distance, d), self.clock.now(kt) if d < s.distance else s.t,
                                                s.ticks + 1)
            if d < ARM_STOP and self.protective is None:
                self.protective = (d, self.clock.now(kt))
                self.collision.protect([manipulator_of(n) for n in self.team.names], d)
                self.society.deliver()
        self._measured_k = max(self._measured_k, k)

    def _cut_all(self) -> None:
        """The time limit: every arm still in motion stops there."""
        for k, doing in enumerate(self.doing):
            if doing is None:
                continue
            try:
                while True:
                    self._arrive(doing.wake)
                    doing.wake = next(doing.motion)
            except (TimeLimitReached, StopIteration):
                pass
            self.doing[k] = None
        self.clock.set(self.clock.limit_k)

    # --- decisions ----------------------------------------------------------------------------

    def _state(self) -> GameState:
        """The game state now: the table the camera shows, each arm at rest (waiting or not)
        or in its activity with the nominal time it has left (at least a tick)."""
        arms = []
        for k in range(self.team.n_arms):
            doing = self.doing[k]
            if doing is None:
                location = self.cells[k].location
                arms.append(ArmState(location, location, self.team.activities.rest(location), 0, self.waiting[k]))
            else:
                arms.append(doing.state._replace(left=max(1, doing.end_k - self.clock.k)))
        return GameState(tuple(int(c) for c in self.board.table.cells), tuple(arms))

    def _decide(self) -> None:
        """Every free arm decides, in the game's order; once play cannot go on, :attr:`stopped`
        says why."""
        team = self.team
        while True:
            state = team.settle(self._state())
            self.waiting = [a.waiting for a in state.arms]
            k = team.turn(state)
            if k is None or self.board.table.done:
                return
            self.stopped = team.stop_reason(state, self.decisions, self.decision_limit)
            if self.stopped:  # the arms are locked, or go round in circles: no more decisions
                return
            mask = team.mask(state, k)
            self.decisions += 1
            held = [c for a in state.arms for c in set(team.held(a)) - {-1}]
            self.held_by_two += len(held) != len(set(held))
            action = int(self.chooser(team, state, k, mask))
            if not 0 <= action < team.n_actions or not mask[action]:
                raise ParameterError("policy", f"chose {action} for {team.names[k]}, which the game does not allow now")
            if action == team.wait_action:
                self.waiting[k] = True
                continue
            self._start(state, k, action)

    def _start(self, state: GameState, k: int, action: int) -> None:
        """Arm ``k``'s control agent starts ``action``: the worker whose work it is takes the
        arm, which starts executing it."""
        team, layout = self.team, self.team.layout
        name, model, arm = team.names[k], team.models[k], state.arms[k]
        if action == team.home_action:
            here = layout.cell_at(arm.location)
            job = Job.of(self.controls[k].name, model.moves[layout.home_location][here].reversed(), here,
                         layout.home_location)
        else:
            # A move is the first job of the work waiting at its cell (the arm's jobs of a Work);
            # an assemble or a clean at the cell the arm is over is its only one.
            outcome = layout.apply(arm.location, team.table_of(state), action)
            work = outcome.kind
            if work is ActionKind.MOVE:
                work = ActionKind.ASSEMBLE if self.board.table.cells[outcome.cell] is Content.PIECE else ActionKind.CLEAN
            role = "assembly" if work is ActionKind.ASSEMBLE else "cleaning"
            job = self.arms[k].jobs(Work(f"{role}.{name}", work, outcome.cell))[0]
        agent = job.agent
        self.controls[k].order(agent, job.cell)
        self.society.deliver()
        if agent in self.workers:
            self.workers[agent].want_arm()
        else:
            self.controls[k].request(manipulator_of(name))
        self.society.deliver()
        assert self.society.protocol.holder(manipulator_of(name)) == agent, "the free arm goes to who asks"
        started = team.decide(state, k, action).arms[k]
        motion = self.arms[k].execute(job)
        self.doing[k] = _Doing(motion, next(motion), job, started, self.clock.k + started.left)

    def _ended(self, k: int) -> None:
        """Arm ``k``'s activity is over: its agent tells everyone the table and gives the arm
        back; a wait on it ends."""
        doing = self.doing[k]
        assert doing is not None
        self.doing[k] = None
        worker = self.workers.get(doing.job.agent)
        if worker is not None:
            worker.report()
        else:
            self.controls[k].release(manipulator_of(self.team.names[k]))
        self.society.deliver()
        self.waiting = [False] * self.team.n_arms

    def _actions(self) -> list[dict[str, Any]]:
        """Every finished action: arm, agent, action, cell (``home`` for a move home), start
        ``t0`` and end ``t1`` [s]."""
        out = []
        for e in self.timeline.events:
            if e.kind is EventKind.ACTION_END:
                agent, arm = e.agent.rsplit(".", 1)
                home = agent == "control"  # the control agent's one job: the arm goes home
                out.append({"arm": arm, "agent": agent, "action": e.detail["action"],
                            "cell": "home" if home else e.detail["cell"], "t0": e.detail["t0"], "t1": e.t})
        return out


class _Control(AutonomousAgent):
    """An arm's control agent: it plays the game for its arm and hands each activity to the
    worker whose work it is (a GOAL), or moves the arm home itself."""

    def order(self, agent: str, cell: int) -> None:
        """Tell ``agent`` to work at ``cell`` (nothing to tell when that is this agent)."""
        if agent != self.name:
            self.communicator.send(Kind.GOAL, agent, cell=cell)


def simulate_team(scene: TeamScene, table: TableState, chooser: Chooser, humans_per_min: float | None = None,
                  seed: int = 0, time_limit_s: float = 600.0, intrusions: list[Intrusion] | None = None) -> TeamResult:
    """Run the society of the arms on ``table`` from home: people come at ``humans_per_min``
    (default: the cell file's rate) seeded by ``seed``, or exactly ``intrusions``."""
    team = scene.team
    if len(table.cells) != team.layout.n_cells:
        raise ParameterError("table", f"has {len(table.cells)} cells but the grid has {team.layout.n_cells} "
                                      f"({team.layout.rows}x{team.layout.cols})")
    if intrusions is None:
        spec = scene.scenes[0].spec
        rate = spec.humans.rate_per_min if humans_per_min is None else humans_per_min
        intrusions = intrusion_schedule(spec, rate, time_limit_s, scene.scenes[0].targets, np.random.default_rng(seed))
    return TeamEpisode(scene, table, chooser, list(intrusions), time_limit_s).run()

