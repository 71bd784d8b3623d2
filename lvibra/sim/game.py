"""GamePlay: the arms' control agents playing the game of the arms (:mod:`lvibra.task.game`), the
:class:`~lvibra.sim.episode.Decisions` of a cell of several arms (or of one arm that plays it).

Each arm is a manipulator resource (``manipulator.<arm>``) with its own assembly and cleaning
agents and a control agent: when its arm is free it reads the table from the shared camera and
where every arm is and what it is doing, and chooses the next activity with a rule or a learned
policy; the worker whose work that is takes the arm, the arm executes the activity, the worker
tells everyone the table and gives the arm back. Moving home (out of the others' way) is the
control agent's own job.

What keeps the arms apart is the game's conflict rule: an activity starts only if its swept
volume cannot touch another arm's current activity nor that arm standing where it ends. An arm
the collision agent stopped stays inside its activity's sweep (it brakes on its path, then
finishes that path), so it is never in another arm's way, and no other arm starts anything its
sweep could touch until the stopped activity is over. Moves are never given up on the way:
they are reserved against each other's in the conflict table, and a move from off the path has
no entry there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import Content, TableState
from lvibra.errors import ParameterError
from lvibra.sim.cell_scene import CellScene
from lvibra.sim.episode import Episode
from lvibra.sim.human import Intrusion
from lvibra.sim.piece import Job
from lvibra.sim.result import SimResult
from lvibra.sim.simulator import simulate
from lvibra.sim.timeline import EventKind, Timeline
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import AuthorityStructure, manipulator_of, team_authority
from lvibra.society.cell import ArmCell, CellState
from lvibra.society.messages import Kind
from lvibra.society.workers import Work, WorkerAgent
from lvibra.task.game import ArmState, GameState, Team
from lvibra.task.play import Chooser


@dataclass
class _Activity:
    """An arm's current activity as the game sees it."""

    job: Job
    state: ArmState
    """The activity in the game's terms (``left`` counts down from its nominal duration)."""
    end_k: int
    """When it would end undisturbed [time steps]."""


class GamePlay:
    """The arms' control agents playing the game with ``chooser`` (see the module docstring)."""

    reviews_moves = False

    def __init__(self, team: Team, chooser: Chooser) -> None:
        self.team, self.chooser = team, chooser
        self.stopped = ""
        self.activity: list[_Activity | None] = [None] * team.n_arms
        self.waiting = [False] * team.n_arms
        self.decisions = 0
        """Decisions taken (waits count)."""
        self.decision_limit = team.decision_limit()
        """The most decisions a task may take (as in the game)."""

    def authority(self, names: tuple[str, ...]) -> AuthorityStructure:
        return team_authority(names)

    def cells(self, board: CellState) -> list[CellState]:
        layout = self.team.layout
        return [ArmCell(layout, m.move_s, layout.home_location, board) for m in self.team.models]

    def join(self, episode: Episode) -> tuple[list[AutonomousAgent], list[AutonomousAgent]]:
        self.episode: Episode = episode
        """The episode this play decides for (one per episode)."""
        names = self.team.names
        self.workers = {f"{role}.{n}": WorkerAgent(f"{role}.{n}", episode.cells[k], True, manipulator_of(n), action)
                        for k, n in enumerate(names)
                        for role, action in (("cleaning", ActionKind.CLEAN), ("assembly", ActionKind.ASSEMBLE))}
        self.controls = [_Control(f"control.{n}") for n in names]
        return [*self.workers.values(), *self.controls], []

    def finishing(self, k: int) -> bool:
        job = self.episode.arms[k].job
        return job is not None and job.action is ActionKind.ASSEMBLE  # a piece on its way to a pack bin

    def still(self, arm: int, k: int) -> int:
        """No tick is skipped: the arms' wakes interleave on one clock, every tick of each."""
        return 0

    def diverts(self, job: Job) -> bool:
        return False

    def _state(self) -> GameState:
        """The game state now: the table the camera shows, each arm at rest (waiting or not)
        or in its activity with the nominal time it has left (at least a tick)."""
        episode, arms = self.episode, []
        for k in range(self.team.n_arms):
            activity = self.activity[k]
            if activity is None:
                location = episode.cells[k].location
                arms.append(ArmState(location, location, self.team.activities.rest(location), 0, self.waiting[k]))
            else:
                arms.append(activity.state._replace(left=max(1, activity.end_k - episode.clock.k)))
        return GameState(tuple(int(c) for c in episode.board.table.cells), tuple(arms))

    def decide(self) -> None:
        """Every free arm decides, in the game's order; once play cannot go on, :attr:`stopped`
        says why."""
        team, episode = self.team, self.episode
        while True:
            state = team.settle(self._state())
            self.waiting = [a.waiting for a in state.arms]
            k = team.turn(state)
            if k is None or episode.board.table.done:
                return
            self.stopped = team.stop_reason(state, self.decisions, self.decision_limit)
            if self.stopped:  # the arms are locked, or go round in circles: no more decisions
                return
            mask = team.mask(state, k)
            self.decisions += 1
            held = [c for a in state.arms for c in set(team.held(a)) - {-1}]
            episode.held_by_two += len(held) != len(set(held))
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
        team, layout, episode = self.team, self.team.layout, self.episode
        name, model, arm = team.names[k], team.models[k], state.arms[k]
        society = episode.society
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
                work = ActionKind.ASSEMBLE if episode.board.table.cells[outcome.cell] is Content.PIECE else ActionKind.CLEAN
            role = "assembly" if work is ActionKind.ASSEMBLE else "cleaning"
            job = episode.arms[k].jobs(Work(f"{role}.{name}", work, outcome.cell))[0]
        agent = job.agent
        self.controls[k].order(agent, job.cell)
        society.deliver()
        if agent in self.workers:
            self.workers[agent].want_arm()
        else:
            self.controls[k].request(manipulator_of(name))
        society.deliver()
        assert society.protocol.holder(manipulator_of(name)) == agent, "the free arm goes to who asks"
        started = team.decide(state, k, action).arms[k]
        self.activity[k] = _Activity(job, started, episode.clock.k + started.left)
        episode.start(k, episode.arms[k].execute(job))

    def ended(self, k: int) -> None:
        """Arm ``k``'s activity is over: its agent tells everyone the table and gives the arm
        back; a wait on it ends."""
        activity = self.activity[k]
        assert activity is not None
        self.activity[k] = None
        worker = self.workers.get(activity.job.agent)
        if worker is not None:
            worker.report()
        else:
            self.controls[k].release(manipulator_of(self.team.names[k]))
        self.episode.society.deliver()
        self.waiting = [False] * self.team.n_arms

    def actions(self, timeline: Timeline) -> list[dict[str, Any]]:
        """Every finished action: arm, agent, action, cell (``home`` for a move home), start
        ``t0`` and end ``t1`` [s]."""
        out = []
        for e in timeline.events:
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


def simulate_team(scene: CellScene, table: TableState, chooser: Chooser, humans_per_min: float | None = None,
                  seed: int = 0, time_limit_s: float = 600.0, intrusions: list[Intrusion] | None = None) -> SimResult:
    """Run the society of the arms of ``scene`` (a :meth:`CellScene.of_team`) on ``table`` from
    home, its control agents playing with ``chooser``: people come at ``humans_per_min``
    (default: the cell file's rate) seeded by ``seed``, or exactly ``intrusions``."""
    team = scene.team
    if team is None:
        raise ParameterError("scene", "has no game of the arms: build it with CellScene.of_team(spec, team)")
    return simulate(scene, table, GamePlay(team, chooser), humans_per_min, seed, time_limit_s, intrusions)
