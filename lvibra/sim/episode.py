"""Episode: one simulated task. It builds the society and the roles of the physical cell (the
clock, the arm, the people, the collision agent's monitor) and runs the loop that wires them.

Time is counted in whole motion periods (1 ms by default). Each round, the control agent (under
dynamic authority) sets who outranks whom, every worker with work asks for the arm at the same
instant, and the protocol settles who holds it; the holder decides where to act, the arm
executes that as jobs of the motion model, and the worker tells everyone the new table. While
the arm moves, the collision agent is called at every control tick (10 ms by default, on a
global grid); when it stops the arm (rule 2 of the society: it requests the manipulator and the
holder is preempted) the arm brakes on its path, holds until it may restart, and the collision
agent releases: the protocol hands the arm back to the interrupted worker, whose job goes on
from where the arm stopped.

The camera reads the table the moment a person changes it. A move under way is then reviewed
at its next control tick, also while the collision agent holds the stopped arm: under dynamic
authority the control agent asks its policy again, from where the move leads; then both
workers ask for the arm, so a cleaning agent with new work preempts the assembly agent (rule
2). The move goes on when its cell is still work of whoever holds the arm (or, while the
collision agent holds it, of whoever gets it back); else the worker gives it up: a moving arm
brakes on its path, a held one stays held, and the next round decides from where it stopped
(:mod:`lvibra.sim.arm`). An assemble or a clean under way is never given up: a person never
reaches into the cell the arm works at.
"""

from __future__ import annotations

import functools

from lvibra.cell.layout import ActionKind, AnyPolicy, cell_name
from lvibra.cell.spec import cell_reference
from lvibra.cell.table import TableState
from lvibra.sim.arm import Arm, Motion
from lvibra.sim.clock import Clock, TimeLimitReached
from lvibra.sim.human import Intrusion
from lvibra.sim.monitor import Monitor, restart_rule
from lvibra.sim.people import People
from lvibra.sim.piece import Job, Piece
from lvibra.sim.result import SimResult, actions_of, ssm_parameters
from lvibra.sim.scene import Scene
from lvibra.sim.timeline import ArmTrack, EventKind, Timeline
from lvibra.society.authority import CAMERA, MANIPULATOR, Authority, fixed_authority
from lvibra.society.camera import CameraAgent
from lvibra.society.cell import CellState
from lvibra.society.collision import CollisionAgent, Order
from lvibra.society.control import ControlAgent
from lvibra.society.messages import Message
from lvibra.society.society import SpecialAgent
from lvibra.society.workers import WORKERS, WorkerAgent

NO_PIECE_LEFT = "no piece left"
"""The reason of a task that ended done."""


class Episode:
    """The state of one simulated task; :meth:`run` it once."""

    def __init__(self, scene: Scene, table: TableState, authority: Authority, policy: AnyPolicy | None,
                 visits: list[Intrusion], time_limit_s: float) -> None:
        model = scene.model
        self.scene = scene
        self.timeline = Timeline()
        self.cell = CellState(model.layout, model.move_s, model.layout.start_location, table)
        self.special = SpecialAgent(fixed_authority(), {MANIPULATOR: True, CAMERA: False})
        self.society = self.special.society
        self.clock = Clock(scene.period, scene.tick_k, self.society, round(time_limit_s / scene.period))
        self.arm = Arm(model, self.cell, self.clock, self.timeline, self, planner=scene.planner)
        self.people = People(scene, visits, self.cell, [(scene, self.arm)], self.clock, self.timeline,
                             self._camera_look)
        self.monitor = Monitor(scene, self.arm, self.people, self.clock)
        dynamic = authority is Authority.DYNAMIC
        self.workers = {name: WorkerAgent(name, self.cell, dynamic) for name in WORKERS}
        self.camera = CameraAgent(self.cell)
        self.collision = CollisionAgent(self.monitor.measure, self.people.present, self.monitor.clearance,
                                        restart_rule(scene.spec.safety))
        self.control = ControlAgent(self.cell, policy) if dynamic and policy is not None else None
        for agent in (*self.workers.values(), self.camera, self.collision, self.control):
            if agent is not None:
                self.special.add(agent)
        self.society.on_deliver = self._record
        self._looks = 0
        """Camera readings so far."""
        self._reviewed = 0
        """Camera readings the move under way has been reviewed against."""

    def _record(self, message: Message) -> None:
        self.timeline.record(self.clock.now(), message, message.receiver in self.society.enabled)

    def _camera_look(self) -> None:
        self.camera.look()
        self.society.deliver()
        self._looks += 1

    # --- the loop -----------------------------------------------------------------------------

    def run(self) -> SimResult:
        """Run the task from home until no piece is left, nobody can act, or the time limit."""
        clock, society, cell = self.clock, self.society, self.cell
        self._camera_look()
        reason = NO_PIECE_LEFT
        while not cell.table.done:
            if clock.reached(clock.k):
                reason = self._out_of_time()
                break
            clock.set(clock.k)
            if self.control is not None:
                self.control.decide()
                self.society.deliver()
            self._everyone_asks()
            holder = society.protocol.holder(MANIPULATOR)
            if holder is None:
                reason = "no agent has work it can do, yet pieces are left"
                break
            try:
                if holder in self.workers:
                    self._work(self.workers[holder])
                else:  # a worker gave its move up while the collision agent held the arm
                    self._run(self.arm.stand())
            except TimeLimitReached:  # in the middle of an action: the episode ends right there
                reason = self._out_of_time()
                break
        self.timeline.record_humans(functools.partial(self.people.tracks, clock.k))
        total = clock.now()
        self.special.destroy()
        spec = self.scene.spec
        result = SimResult(
            cell.table.done, reason, total, cell.table, self.arm.packed, self.timeline, actions_of(self.timeline),
            self.collision.stops, self.people.visits, self.monitor.separation,
            ssm_parameters(spec.safety), self.arm.pieces, self.scene.model.joint_names, self.scene.period,
        )
        self.timeline.cell = {"cell": cell_reference(spec), "rows": spec.grid.rows, "cols": spec.grid.cols,
                              "digest": spec.digest()}
        self.timeline.record_arms(lambda: [ArmTrack.of("", result.trajectory(), spec.safety.control_tick)])
        return result

    def _out_of_time(self) -> str:
        return f"time limit {self.clock.now(self.clock.limit_k):g} s reached with pieces left"

    def _everyone_asks(self) -> None:
        """Every worker with work asks for the arm at the same instant; the protocol settles
        who holds it."""
        for name in ("assembly", "cleaning"):
            self.workers[name].want_arm()
        self.society.deliver()

    def _work(self, worker: WorkerAgent) -> None:
        """The holder's turn: it decides, the arm executes, it reports and releases."""
        seen = worker.world.facts.get("table")
        work = worker.decide()
        self._reviewed = self._looks
        if work is not None:
            for job in self.arm.jobs(work):
                if job.action is not ActionKind.MOVE and not worker.keeps(work, seen):
                    break
                self._run(self.arm.execute(job))
                if job.diverted or self.cell.table.done:
                    break
        worker.report()
        self.society.deliver()

    def _run(self, motion: Motion) -> None:
        """Execute the arm's motion: at each control tick the people move on first."""
        for wake in motion:
            self.clock.set(wake.k)
            if wake.tick:
                self.people.advance(wake.k)

    # --- what the arm meets at a control tick (arm.Surroundings) --------------------------------

    def watch(self) -> Order | None:
        """The collision agent watches the working arm; when it stops it, the society hands it
        the arm at once."""
        order = self.collision.watch()
        if order is not None and order.stop:
            self.society.deliver()
        return order

    def braking(self, piece: Piece, t: float) -> None:
        """The monitor keeps the separation while the arm brakes."""
        self.monitor.record_braking(piece, t)

    def diverts(self, job: Job) -> bool:
        """Review the move ``job`` when the camera has read the table since the last review:
        True when its worker gives it up (see the module docstring)."""
        if self._reviewed == self._looks:
            return False
        self._reviewed = self._looks
        reason = self._why_give_up(job)
        if reason is not None:
            self.timeline.add(self.clock.now(), EventKind.DIVERT, job.agent, job=job.label, reason=reason)
        return reason is not None

    def _why_give_up(self, job: Job) -> str | None:
        """Why ``job``'s worker gives its move up now, or None where the move goes on."""
        if self.cell.table.done:  # the last piece was taken: nothing is left to move for
            return "no piece left"
        if self.control is not None:
            choice = self.control.choice(job.end_location)
            if choice == (job.agent, job.cell):
                return None
            self.control.decide(job.end_location)
            self.society.deliver()
            if choice[0] == job.agent:
                return f"the control agent chose {cell_name(choice[1])}"
        self._everyone_asks()
        protocol = self.society.protocol
        holder = protocol.holder(MANIPULATOR)
        if holder not in self.workers:  # the collision agent holds the stopped arm: who gets it back
            holder = protocol.next_holder(MANIPULATOR)
        if holder is not None and job.cell in self.workers[holder].work():
            return None
        if holder in (job.agent, None):
            return f"no {self.workers[job.agent].action.value} at {cell_name(job.cell)}"
        return f"preempted by {holder}"

    def still(self, k: int) -> int:
        """Ticks from ``k`` on with nothing to decide for the stopped arm: before the people's
        next milestone, and, under the restart rule, while no restart can be due."""
        quiet = self.people.still(k, self.clock.tick_k)
        if quiet and self.collision.restart is not None:
            quiet = min(quiet, self.monitor.still(k, self.clock.tick_k))
        return quiet

    def hold(self) -> bool:
        """The collision agent keeps the stopped arm, or gives it back (resume)."""
        if self.collision.hold():
            return True
        self.timeline.add(self.clock.now(), EventKind.RESUME, "collision", restart=self.people.present())
        self.society.deliver()
        return False
