"""Two-arm plans: who does what when, by the exact solver, a rule or a policy.

* ``exact`` -- A* over the game's states (:mod:`lvibra.learning.game`) with an admissible bound
  on the time still needed; the first finished state it takes out of the queue is a proven
  minimum makespan within the game's rules.
* ``greedy`` -- a free arm takes the piece nearest to it (shortest moveTo) that no arm holds and
  it may move to now; cleans it if it is PT, then assembles it; waits when there is none.
* ``fixed`` -- VIBRA's fixed authority per arm: while any free cell holds trash (T or PT), go to
  the nearest and clean it; then the nearest piece.
* ``one-arm`` -- the faster arm alone, with the single-arm optimum, the other waiting at home.

Both rules share :func:`_choose`, which keeps them from waiting for ever in a shared workspace:
an arm the game keeps over a cell works that cell, "nearest" means nearest among the cells it
could work on arrival (the other arm not in the way) before the others, a move to a cell it
could not work comes after waiting, and no choice is taken that leads, through moves that are
the only ones allowed, to a lock or back round to a state already passed, while another is
allowed. A rule may still lock or go round where its one-step view cannot see it coming
(``bench/two_arm.py`` counts the plans that do not finish).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lvibra.cell.layout import HOME, ActionKind
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.game import GameState, Team
from lvibra.learning.team_bound import bound_for
from lvibra.motion.primitive import Primitive
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder

Chooser = Callable[[Team, GameState, int, np.ndarray], int]
"""A rule or policy: (team, state, arm whose turn it is, its action mask) -> action."""


@dataclass(frozen=True)
class TeamAction:
    """One decision of one arm and when it ran."""

    arm: str
    action: str
    """``move``, ``assemble``, ``clean`` or ``wait`` (the game offers no failed assemble)."""
    cell: str
    """The cell moved to or acted on; for a wait, where the arm waits."""
    t0: float
    """Start [s] from the start of the task."""
    t1: float
    """End [s]."""
    primitive: Primitive | None = field(default=None, compare=False, repr=False)
    """The motion that executes it (None for a wait)."""

    def to_dict(self) -> dict[str, object]:
        """The ``plan --json`` entry."""
        return {"arm": self.arm, "action": self.action, "cell": self.cell, "t0": self.t0, "t1": self.t1}


@dataclass(frozen=True)
class TeamPlan:
    """A two-arm task from a start table, both arms starting at home."""

    start: TableState
    actions: tuple[TeamAction, ...]
    done: bool
    total_s: float
    """The makespan [s]: when the last piece is packed (when the plan stops, if not done)."""
    solver: str
    reason: str = ""

    def to_dict(self) -> dict[str, object]:
        """The ``plan --json`` output of a two-arm cell."""
        out: dict[str, object] = {"done": self.done, "total_s": self.total_s,
                                  "actions": [a.to_dict() for a in self.actions]}
        if self.reason:
            out["reason"] = self.reason
        return out


def trajectories(team: Team, plan: TeamPlan) -> tuple[Trajectory, Trajectory]:
    """Each arm's sampled joint trajectory on one time base, from 0 to the plan's end (the
    makespan, or the last activity's end if later): its motions, and holds while it waits or
    stands."""
    period = team.period
    end = max([round(a.t1 / period) for a in plan.actions] + [round(plan.total_s / period)])
    out = []
    for k, name in enumerate(team.names):
        model = team.models[k]
        builder = TrajectoryBuilder(model.joint_names, period)
        q, here, tick = model.location_q[team.layout.home_location], HOME, 0
        for action in (a for a in plan.actions if a.arm == name and a.primitive is not None):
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
    return out[0], out[1]


def export_dict(team: Team, plan: TeamPlan) -> dict[str, object]:
    """The two-arm trajectory JSON of a plan (:func:`paths_dict`)."""
    return paths_dict(team, trajectories(team, plan))


def paths_dict(team: Team, paths: tuple[Trajectory, Trajectory]) -> dict[str, object]:
    """The two-arm trajectory JSON: ``{"dt", "t", "arms": [{"name", "robot_urdf",
    "base_pose", "joint_names", "q", "qd", "qdd"}], "segments": [{"arm", "label", "action",
    "from", "to", "t0", "t1"}]}``, both arms' ``paths`` on one time base; an arm whose path
    carries its tool poses has ``"tool_pose"`` too (as in the one-arm JSON)."""
    arms, segments = [], []
    for name, model, path in zip(team.names, team.models, paths, strict=True):
        arms.append({"name": name, "robot_urdf": model.robot_urdf, "base_pose": list(model.base_pose),
                     "joint_names": list(model.joint_names), "q": path.q.tolist(), "qd": path.qd.tolist(),
                     "qdd": path.qdd.tolist()})
        if path.tool is not None:
            arms[-1]["tool_pose"] = path.tool.tolist()
        segments += [{"arm": name, **span.to_dict()} for span in path.segments]
    segments.sort(key=lambda s: (s["t0"], team.names.index(str(s["arm"]))))
    return {"dt": team.period, "t": paths[0].t.tolist(), "arms": arms, "segments": segments}


def record(team: Team, table: TableState, decisions: list[tuple[int, int, int]], done: bool, end: int,
           solver: str, reason: str = "") -> TeamPlan:
    """A TeamPlan from decisions (tick, arm, action) replayed through the game."""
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
    actions = tuple(TeamAction(str(r[0]), str(r[1]), str(r[2]), float(r[3]), float(r[4]), r[5]) for r in rows)  # type: ignore[arg-type]
    return TeamPlan(table, actions, done, team.seconds(end), solver, reason)


def run(team: Team, table: TableState, chooser: Chooser, solver: str, max_decisions: int = 0) -> TeamPlan:
    """Play the game from ``table`` with ``chooser`` deciding for both arms."""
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


# --- rules --------------------------------------------------------------------------------

def _choose(team: Team, state: GameState, k: int, mask: np.ndarray, cells: list[int]) -> int:
    """The rules' common choice: work the cell the arm is over if it is one of ``cells`` (or if
    the arm may not leave it), else move to the nearest of ``cells`` it could work on arrival
    (the other arm not in the way), else the nearest. When that is not allowed: wait, if the
    other arm is busy and this one is not in its way, or if the other decides next and can make
    room; else the next choice after which the other may work its own cell, else the next
    choice, a move to a cell the arm could not work on arrival after waiting. Never a choice
    that leads to a lock (:func:`_locks`) while another is allowed."""
    layout, arm = team.layout, state.arms[k]
    here = layout.cell_at(arm.location)
    ranked = []
    # The game keeps an arm over a cell that holds something until it works it or backs off;
    # waiting there for the rule's next cell would wait forever: it works the cell instead.
    held = here >= 0 and state.table[here] != Content.EMPTY and not mask[: layout.n_cells].any()
    if here in cells or held:
        dirty = state.table[here] in (Content.PIECE_TRASH, Content.TRASH)
        ranked.append(layout.clean_action if dirty else layout.assemble_action)
    times = team.models[k].move_s[arm.location]
    # Nearest first, but a cell the other arm keeps this one from working (standing where its
    # current activity ends) after every cell it could work on arrival.
    targets = sorted((c for c in cells if c != here), key=lambda c: (not _workable(team, state, k, c), times[c], c))
    ranked += [layout.move_action(c) for c in targets]
    if ranked and mask[ranked[0]] and not _locks(team, state, ranked[0]):
        return ranked[0]
    other = state.arms[1 - k]
    wait = team.wait_action
    if mask[wait] and other.left > 0 and not _blocks(team, state, k) and not _locks(team, state, wait):
        return wait  # the other arm is busy and this one is not in its way
    if mask[wait] and other.left == 0 and _can_free(team, state, k) and not _locks(team, state, wait):
        return wait  # the other arm decides next and can make room
    allowed = [a for a in ranked if mask[a]] + [int(a) for a in np.flatnonzero(mask) if a not in ranked]
    if mask[team.home_action]:  # out of the way before anywhere else the rule did not ask for
        allowed.remove(team.home_action)
        allowed.insert(len([a for a in ranked if mask[a]]), team.home_action)
    # The other arm waits on this one: prefer what lets it work its own cell afterwards; going
    # where the other arm keeps this one from working is pointless while it may wait instead.
    n = layout.n_cells
    return min(allowed, key=lambda a: (_locks(team, state, a), not _frees(team, state, k, a),
                                       a < n and not _workable(team, state, k, a), allowed.index(a)))


def _locks(team: Team, state: GameState, action: int, depth: int = 16) -> bool:
    """Whether ``action`` of the arm whose turn it is leads, through choices that are the only
    ones allowed (``depth`` of them at most), to a lock: a state where the task is not done
    and the arm whose turn it is may do nothing, or back to a state already passed (the arms
    then go round for ever)."""
    after, _ = team.step(state, action, checked=False)
    seen = {state}
    for _ in range(depth):
        k = team.turn(after)
        if k is None or team.done(after):
            return False
        if after in seen:
            return True
        seen.add(after)
        options = team.options(after, k)
        if len(options) != 1:
            return not options
        after, _ = team.step(after, options[0], checked=False)
    return False


def _workable(team: Team, state: GameState, k: int, cell: int) -> bool:
    """Whether arm ``k``, once over ``cell``, could work it (clean or assemble) with the other
    arm standing where its current activity ends."""
    location = team.layout.location_of(cell)
    mine = team.at_rest(state.arms[k]._replace(location=location))
    other = team.at_rest(state.arms[1 - k])
    after = GameState(state.table, (mine, other) if k == 0 else (other, mine))
    return bool(team.mask(after, k)[team.layout.n_cells : team.home_action].any())


def _blocks(team: Team, state: GameState, k: int) -> bool:
    """Whether arm ``k``, standing where it is, would keep the busy other arm from working the
    cell its activity ends over."""
    other = state.arms[1 - k]
    if team.layout.cell_at(other.location) < 0:
        return False
    done = team.at_rest(other)
    mine = state.arms[k]._replace(waiting=True)
    after = GameState(state.table, (mine, done) if k == 0 else (done, mine))
    return not team.mask(after, 1 - k)[team.layout.n_cells : team.home_action].any()


def _can_free(team: Team, state: GameState, k: int) -> bool:
    """Whether the idle other arm has an action after which arm ``k`` may work its cell."""
    arm = state.arms[k]
    waiting = arm._replace(waiting=True)
    after = GameState(state.table, (waiting, state.arms[1]) if k == 0 else (state.arms[0], waiting))
    mask = team.mask(after, 1 - k)
    return any(_frees(team, after, 1 - k, int(b)) for b in np.flatnonzero(mask[: team.wait_action]))


def _frees(team: Team, state: GameState, k: int, action: int) -> bool:
    """Whether, once ``action`` of arm ``k`` ends, the other arm may work the cell it is over."""
    after = team.decide(state, k, action)
    mine, other = after.arms[k], after.arms[1 - k]
    resting = team.at_rest(mine)
    freed = other._replace(waiting=False)
    arms = (resting, freed) if k == 0 else (freed, resting)
    mask = team.mask(GameState(after.table, arms), 1 - k)
    return bool(mask[team.layout.n_cells : team.home_action].any())


def _claimed(team: Team, state: GameState, k: int) -> set[int]:
    return {c for c in team.held(state.arms[1 - k]) if c >= 0}


def greedy(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """The nearest piece no arm holds; clean it if it needs it, then assemble it."""
    claimed = _claimed(team, state, k)
    pieces = [c for c, v in enumerate(state.table) if v in (Content.PIECE, Content.PIECE_TRASH) and c not in claimed]
    return _choose(team, state, k, mask, pieces)


def fixed(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """VIBRA's fixed authority for each arm: clean every trash first, then assemble."""
    claimed = _claimed(team, state, k)
    free = [c for c in range(team.layout.n_cells) if c not in claimed]
    dirty = [c for c in free if state.table[c] in (Content.TRASH, Content.PIECE_TRASH)]
    pieces = [c for c in free if state.table[c] == Content.PIECE]
    return _choose(team, state, k, mask, dirty or pieces)


def one_arm(team: Team, table: TableState) -> TeamPlan:
    """The faster arm alone with its single-arm optimum (the closed form, at any grid size);
    the other waits at home throughout."""
    from lvibra.learning.closed_form import closed_form_plan

    plans = [closed_form_plan(team.models[k], table) for k in range(2)]
    best = min(range(2), key=lambda k: (plans[k].total_s, k))
    actions = iter(plans[best].actions)

    def choose(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        return next(actions, team.wait_action) if k == best else team.wait_action

    return run(team, table, choose, "one-arm")


# --- exact --------------------------------------------------------------------------------

def exact(team: Team, table: TableState, max_states: int = 5_000_000) -> TeamPlan:
    """The minimum-makespan plan, proven optimal within the game's rules (A* with the
    admissible :class:`~lvibra.learning.team_bound.TeamBound`; a state is expanded again if it is reached earlier later)."""
    start = team.start(table)
    if team.done(start):
        return TeamPlan(table, (), True, 0.0, "exact")
    bound = bound_for(team)
    counter = itertools.count()
    # Each state reached: the earliest tick it is reached at, and how (parent, tick, arm, action).
    reached: dict[GameState, tuple[int, GameState | None, int, int, int]] = {start: (0, None, 0, 0, 0)}
    queue = [(bound(start), 0, next(counter), start)]  # ties: the deeper state first (-g)
    push, pop, step, done, turn, options = heapq.heappush, heapq.heappop, team.step, team.done, team.turn, team.options
    while queue:
        _, g, _, state = pop(queue)
        g = -g
        if g > reached[state][0]:
            continue  # reached earlier since it was queued
        if done(state):
            decisions = []
            _, before, tick, arm, choice = reached[state]
            while before is not None:
                decisions.append((tick, arm, choice))
                _, before, tick, arm, choice = reached[before]
            return record(team, table, decisions[::-1], True, g, "exact")
        if len(reached) > max_states:
            raise LvibraError(f"the exact two-arm search passed {max_states:,} states; use a smaller table")
        k = turn(state)
        assert k is not None  # step() stops where an arm may decide, or at the end
        for action in options(state, k):
            nxt, dt = step(state, action, checked=False)
            g2 = g + dt
            known = reached.get(nxt)
            if known is None or g2 < known[0]:
                reached[nxt] = (g2, state, g, k, action)
                push(queue, (g2 + bound(nxt), -g2, next(counter), nxt))
    return record(team, table, [], False, 0, "exact", "no order of actions finishes the task within the arms' conflicts")


RULES: dict[str, Chooser] = {"greedy": greedy, "fixed": fixed}
"""The rule-based two-arm solvers."""


def plan_team(team: Team, table: TableState, solver: str) -> TeamPlan:
    """Plan ``table`` with ``solver``: exact, greedy, fixed or one-arm."""
    if solver == "exact":
        return exact(team, table)
    if solver == "one-arm":
        return one_arm(team, table)
    if solver in RULES:
        return run(team, table, RULES[solver], solver)
    raise LvibraError(f"unknown two-arm solver {solver!r}; use exact, greedy, fixed or one-arm")
