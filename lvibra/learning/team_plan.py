"""Two-arm plans: who does what when, by the exact solver, a rule or a policy.

* ``exact`` -- A* over the game's states (:mod:`lvibra.learning.game`) with an admissible bound
  on the time still needed; the first finished state it takes out of the queue is a proven
  minimum makespan within the game's rules.
* ``greedy`` -- a free arm takes the piece nearest to it (shortest moveTo) that no arm holds and
  it may move to now; cleans it if it is PT, then assembles it; waits when there is none.
* ``fixed`` -- VIBRA's fixed authority per arm: while any free cell holds trash (T or PT), go to
  the nearest and clean it; then the nearest piece.
* ``one-arm`` -- the faster arm alone, with the single-arm optimum, the other waiting at home.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError
from lvibra.learning.game import GameState, Team

Chooser = Callable[[Team, GameState, int, np.ndarray], int]
"""A rule or policy: (team, state, arm whose turn it is, its action mask) -> action."""


@dataclass(frozen=True)
class TeamAction:
    """One decision of one arm and when it ran."""

    arm: str
    action: str
    """``move``, ``assemble``, ``assemble_fail``, ``clean`` or ``wait``."""
    cell: str
    """The cell moved to or acted on; for a wait, where the arm waits."""
    t0: float
    """Start [s] from the start of the task."""
    t1: float
    """End [s]."""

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
        if now != tick or team.turn(state) != k:
            raise LvibraError("a recorded decision does not replay")  # a bug, not an input error
        for arm, row in list(open_wait.items()):
            if not state.arms[arm].waiting:
                row[4] = team.seconds(now)
                del open_wait[arm]
        arm = state.arms[k]
        layout = team.layout
        if action == team.wait_action:
            last = latest.get(k)
            if last is not None and last[1] == "wait" and last[4] == team.seconds(now):
                open_wait[k] = last  # one wait row for a wait taken up again at once
                state = team.decide(state, k, action)
                continue
            row = [team.names[k], "wait", layout.locations[arm.location], team.seconds(now), None]
            open_wait[k] = row
        else:
            outcome = layout.apply(arm.location, team.table_of(state), action)
            activity = team.activities.of(arm.location, outcome)
            row = [team.names[k], str(outcome.kind), f"c{outcome.cell}", team.seconds(now),
                   team.seconds(now + team.ticks(k, activity))]
        latest[k] = row
        rows.append(row)
        state = team.decide(state, k, action)
    for row in open_wait.values():
        row[4] = team.seconds(end)
    actions = tuple(TeamAction(str(r[0]), str(r[1]), str(r[2]), float(r[3]), float(r[4])) for r in rows)  # type: ignore[arg-type]
    return TeamPlan(table, actions, done, team.seconds(end), solver, reason)


def run(team: Team, table: TableState, chooser: Chooser, solver: str, max_decisions: int = 0) -> TeamPlan:
    """Play the game from ``table`` with ``chooser`` deciding for both arms."""
    limit = max_decisions or 4 * team.layout.step_limit
    state = team.start(table)
    now = 0
    decisions: list[tuple[int, int, int]] = []
    while not team.done(state):
        k = team.turn(state)
        if k is None:
            state, dt = team.advance(state)
            now += dt
            continue
        if len(decisions) >= limit:
            return record(team, table, decisions, False, now, solver, f"stopped after {limit} decisions")
        mask = team.mask(state, k)
        if not mask.any():
            return record(team, table, decisions, False, now, solver,
                          f"{team.names[k]} can do nothing: every action conflicts with the other arm")
        action = chooser(team, state, k, mask)
        if not mask[action]:
            return record(team, table, decisions, False, now, solver,
                          f"{solver} chose {team.action_name(action)} for {team.names[k]}, which it may not do now")
        decisions.append((now, k, action))
        state = team.decide(state, k, action)
    return record(team, table, decisions, True, now, solver)


# --- rules --------------------------------------------------------------------------------

def _nearest(team: Team, state: GameState, k: int, mask: np.ndarray, cells: list[int]) -> int:
    arm = state.arms[k]
    here = team.layout.cell_at(arm.location)
    if here in cells:
        return -1
    reachable = [c for c in cells if mask[team.layout.move_action(c)]]
    if not reachable:
        return team.wait_action
    times = [team.models[k].move_s[arm.location][c] for c in reachable]
    return team.layout.move_action(reachable[int(np.argmin(times))])


def _claimed(team: Team, state: GameState, k: int) -> set[int]:
    return {c for c in team.held(state.arms[1 - k]) if c >= 0}


def greedy(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """The nearest piece no arm holds; clean it if it needs it, then assemble it."""
    layout = team.layout
    claimed = _claimed(team, state, k)
    pieces = [c for c, v in enumerate(state.table) if v in (Content.PIECE, Content.PIECE_TRASH) and c not in claimed]
    choice = _nearest(team, state, k, mask, pieces)
    if choice == -1:
        here = layout.cell_at(state.arms[k].location)
        choice = layout.clean_action if state.table[here] == Content.PIECE_TRASH else layout.assemble_action
    return choice if mask[choice] else team.wait_action


def fixed(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
    """VIBRA's fixed authority for each arm: clean every trash first, then assemble."""
    layout = team.layout
    claimed = _claimed(team, state, k)
    free = [c for c in range(layout.n_cells) if c not in claimed]
    dirty = [c for c in free if state.table[c] in (Content.TRASH, Content.PIECE_TRASH)]
    if dirty:
        choice = _nearest(team, state, k, mask, dirty)
        choice = layout.clean_action if choice == -1 else choice
    elif any(state.table[c] in (Content.TRASH, Content.PIECE_TRASH) for c in claimed):
        choice = team.wait_action  # the other arm is on trash: cleaning comes first
    else:
        pieces = [c for c in free if state.table[c] == Content.PIECE]
        choice = _nearest(team, state, k, mask, pieces)
        choice = layout.assemble_action if choice == -1 else choice
    return choice if mask[choice] else team.wait_action


def one_arm(team: Team, table: TableState) -> TeamPlan:
    """The faster arm alone with its single-arm optimum; the other waits at home throughout."""
    from lvibra.learning.exact import solve_table

    best = min(range(2), key=lambda k: (solve_table(team.models[k], table).total_s, k))
    actions = iter(solve_table(team.models[best], table).actions)

    def choose(team: Team, state: GameState, k: int, mask: np.ndarray) -> int:
        return next(actions, team.wait_action) if k == best else team.wait_action

    return run(team, table, choose, "one-arm")


# --- exact --------------------------------------------------------------------------------

class _Bound:
    """An admissible lower bound [ticks] of the makespan still to come from a state."""

    def __init__(self, team: Team) -> None:
        layout = team.layout
        acts = team.activities
        n = layout.n_cells
        assemble = np.array([[team.ticks(k, acts.act(ActionKind.ASSEMBLE, c)) for c in range(n)] for k in range(2)])
        clean = np.array([[team.ticks(k, acts.act(ActionKind.CLEAN, c)) for c in range(n)] for k in range(2)])
        move_in = np.array([[min(team.ticks(k, acts.move(l, c)) for l in range(layout.n_locations)
                                 if l != layout.location_of(c)) for c in range(n)] for k in range(2)])
        self.piece = (assemble).min(axis=0)                   # P: assemble
        self.dirty = (assemble + clean).min(axis=0)           # PT: clean, then assemble
        self.move_in = move_in.min(axis=0)
        self.assemble_min = assemble.min(axis=0)
        self.layout = layout

    def __call__(self, state: GameState) -> int:
        layout = self.layout
        here = {layout.cell_at(a.location) for a in state.arms}
        busy = {a.cell: a for a in state.arms if a.left > 0 and a.cell >= 0}
        costs = []
        for c, v in enumerate(state.table):
            if v != Content.PIECE and v != Content.PIECE_TRASH:
                continue
            arm = busy.get(c)
            if arm is not None and v == Content.PIECE and arm.content == Content.EMPTY:
                costs.append(arm.left)  # being assembled: packed when its activity ends
            elif arm is not None and v == Content.PIECE_TRASH and arm.content == Content.PIECE:
                costs.append(arm.left + int(self.assemble_min[c]))  # being cleaned
            else:
                work = int(self.piece[c] if v == Content.PIECE else self.dirty[c])
                costs.append(work + (0 if c in here else int(self.move_in[c])))
        if not costs:
            return 0
        return max(max(costs), -(-sum(costs) // 2))


def exact(team: Team, table: TableState, max_states: int = 5_000_000) -> TeamPlan:
    """The minimum-makespan plan, proven optimal within the game's rules (A*)."""
    start = team.start(table)
    if team.done(start):
        return TeamPlan(table, (), True, 0.0, "exact")
    bound = _Bound(team)
    counter = itertools.count()
    best = {start: 0}
    parent: dict[GameState, tuple[GameState, int, int, int]] = {}
    queue = [(bound(start), 0, next(counter), start)]
    while queue:
        _, g, _, state = heapq.heappop(queue)
        if g > best[state]:
            continue
        if team.done(state):
            decisions = []
            while state in parent:
                state, tick, k, action = parent[state]
                decisions.append((tick, k, action))
            return record(team, table, decisions[::-1], True, g, "exact")
        if len(best) > max_states:
            raise LvibraError(f"the exact two-arm search passed {max_states:,} states; use a smaller table")
        k = team.turn(state)
        assert k is not None
        for action in np.flatnonzero(team.mask(state, k)):
            nxt, dt = team.step(state, int(action))
            g2 = g + dt
            if g2 < best.get(nxt, 1 << 62):
                best[nxt] = g2
                parent[nxt] = (state, g, k, int(action))
                heapq.heappush(queue, (g2 + bound(nxt), g2, next(counter), nxt))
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
