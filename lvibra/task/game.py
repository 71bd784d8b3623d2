"""The cell's task for any number of arms: one table, N arms, a cooperative Markov game (paper
section 7). One arm is a team of one; two and three arms share the table through the same rules.

Each arm decides when it is free. It may move to a cell, assemble or clean at the cell it is
over (:class:`~lvibra.cell.layout.Layout`'s actions, with their effects), or **wait** until
another arm's current activity ends. Every arm starts at home, free, at time 0; when several
are free at the same moment the lowest index decides first, then the next, knowing the choices
before it. Time advances from one activity end to the next; an activity's effect on the table
is applied when it ends.

Only actions that do something are offered: a move goes to a cell that holds something (P, PT
or T), assemble is offered only at a P and clean only at T or PT (the camera tells the agents
what lies where). An arm finishes what it went for: over a cell that still holds something it
cleans or assembles there (or waits), and moves on only from an empty cell, home or pack, or
when its work there conflicts with another arm (it backs off). An arm over a cell that may do
nothing else, not even wait, may go **home** (the reverse of its home -> cell move), out of the
other arms' way.
Cleaning trash that blocks nothing stays a choice, as in the paper: going to a T is offered.

An arm may wait while another is busy, or, when all are free, to pass the turn to the next arm
that decides, if that arm may do something (act, or pass the turn on in the same way to an arm
after it that may act); so the arms never all wait on each other.
Every wait ends when an activity ends. A wait also ends when the arm on turn may do nothing
while others wait (:meth:`Team.settle`): then their waits end and this arm waits.

Two rules keep the arms apart:

* **holding**: an arm holds the cell it is over, and from the start of an activity the cells the
  activity starts and ends over, until it ends. No arm moves to a cell another holds.
* **conflicts**: an activity may start only if it conflicts (:mod:`lvibra.motion.conflicts`, one
  table for every pair of arms) with no other arm's current activity nor with that arm standing
  where its activity ends. The next arm's choice is checked against this one in turn.

The objective is the **makespan**: the time the last piece is packed (the end of the assemble
after which no cell holds P or PT). Times are whole sampling periods (ticks), so sums are exact.
The tables the rules read are built once (:mod:`lvibra.task.tables`).
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import Content, TableState
from lvibra.errors import LvibraError, ParameterError
from lvibra.motion.conflicts import Activities, ConflictTable
from lvibra.motion.model import MotionModel
from lvibra.task.tables import GameTables


class ArmState(NamedTuple):
    """One arm in a game state."""

    location: int
    """Where the arm is, or where its current activity ends (a Layout location)."""
    origin: int
    """Where its current activity started (``location`` when it rests)."""
    activity: int
    """Its current activity (:class:`Activities` encoding); a rest when idle or waiting."""
    left: int
    """Ticks until the activity ends (0: the arm is free)."""
    waiting: bool = False
    """It waits for another arm's activity to end."""
    cell: int = -1
    """The cell the activity changes when it ends (-1: none)."""
    content: int = 0
    """That cell's content afterwards."""


class GameState(NamedTuple):
    """The table and every arm; hashable, and free of absolute time."""

    table: tuple[int, ...]
    """Content digit of every cell."""
    arms: tuple[ArmState, ...]


def _arm(fields: tuple[int, int, int, int, bool, int, int]) -> ArmState:
    """An ArmState from all its fields, without NamedTuple's argument handling (hot paths)."""
    return tuple.__new__(ArmState, fields)  # type: ignore[no-any-return]


def _game(fields: tuple[tuple[int, ...], tuple[ArmState, ...]]) -> GameState:
    return tuple.__new__(GameState, fields)  # type: ignore[no-any-return]


_PIECE, _PIECE_TRASH = int(Content.PIECE), int(Content.PIECE_TRASH)


@dataclass(frozen=True)
class Team:
    """N arms on one grid: their motion models, the conflict table of every pair, and the
    game's rules. Build it with :meth:`of` (or :func:`lvibra.task.build.build_team` from a
    cell file)."""

    names: tuple[str, ...]
    models: tuple[MotionModel, ...]
    pairs: tuple[ConflictTable, ...]
    """The conflict table of every pair ``i < j``, in the order (0, 1), (0, 2), ..., (1, 2), ..."""
    tables: GameTables = field(repr=False, compare=False)
    _masks: dict[tuple[object, ...], np.ndarray] = field(default_factory=dict, repr=False, compare=False)
    _options: dict[tuple[object, ...], tuple[int, ...]] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def of(cls, names: tuple[str, ...], models: tuple[MotionModel, ...], pairs: tuple[ConflictTable, ...]) -> Team:
        """The team of ``models`` (one grid, one sampling period) named ``names`` (one distinct
        name each) with the conflict table of every pair of them, in :func:`pair_index` order
        (each table names its two arms, which must be that pair's)."""
        names = tuple(names)
        if len(names) != len(models) or len(set(names)) != len(names) or not all(isinstance(n, str) for n in names):
            raise ParameterError("names", f"= {names!r} must be {len(models)} distinct arm names, one per motion model")
        expected = [(names[i], names[j]) for i, j in itertools.combinations(range(len(names)), 2)]
        found = [tuple(getattr(p, "arms", ())) for p in pairs]
        if found != expected:
            raise ParameterError("pairs", f"name the arms {found}; the conflict tables of {len(names)} arms are, in "
                                          f"order, {expected}")
        return cls(names, models, pairs, GameTables.build(models, pairs))

    @property
    def n_arms(self) -> int:
        """N, the arms."""
        return len(self.models)

    @property
    def layout(self) -> Layout:
        """Each arm's encoding of locations and actions (all share the grid)."""
        return self.tables.layout

    @property
    def activities(self) -> Activities:
        """Each arm's encoding of activities."""
        return self.tables.activities

    @property
    def period(self) -> float:
        """One tick [s]."""
        return self.models[0].period

    @property
    def home_action(self) -> int:
        """The index of going home from a cell (:attr:`Layout.home_action`, N + 2)."""
        return self.tables.home

    @property
    def wait_action(self) -> int:
        """The index of wait (:attr:`Layout.wait_action`, N + 3)."""
        return self.tables.wait

    @property
    def n_actions(self) -> int:
        """Actions per arm: the Layout's N + 2, home and wait."""
        return self.layout.n_team_actions

    def conflict_table(self, i: int, j: int) -> np.ndarray:
        """(A, A) bool: ``[a, b]`` when activity ``a`` of arm ``i`` and ``b`` of arm ``j``
        may not run at the same time (read-only)."""
        return self.tables.pair_table(i, j)

    @property
    def durations(self) -> np.ndarray:
        """(N_arms, A) ticks of every activity of each arm (0 for a rest); read-only."""
        return self.tables.durations

    def ticks(self, arm: int, activity: int) -> int:
        """Duration of ``activity`` of ``arm`` in ticks."""
        return self.tables.tick_list[arm][activity]

    def seconds(self, ticks: int) -> float:
        """``ticks`` in seconds."""
        return round(ticks * self.period, 9)

    def action_name(self, action: int) -> str:
        """``"move c3"``, ``"assemble"``, ``"clean"``, ``"move home"`` or ``"wait"``."""
        return self.layout.team_action_name(action)

    # --- states -------------------------------------------------------------------------

    def start(self, table: TableState) -> GameState:
        """Every arm at home, free, over ``table``."""
        if len(table.cells) != self.layout.n_cells:
            raise LvibraError(f"table {table} has {len(table.cells)} cells but the grid has {self.layout.n_cells}")
        home = self.layout.home_location
        arm = ArmState(home, home, self.activities.rest(home), 0)
        return GameState(tuple(int(c) for c in table.cells), (arm,) * self.n_arms)

    def table_of(self, state: GameState) -> TableState:
        """The state's table as a TableState."""
        layout = self.layout
        return TableState(layout.rows, layout.cols, tuple(Content(c) for c in state.table))

    @staticmethod
    def done(state: GameState) -> bool:
        """No cell holds a piece (P or PT)."""
        table = state.table
        return not (_PIECE in table or _PIECE_TRASH in table)

    @staticmethod
    def turn(state: GameState) -> int | None:
        """The arm that decides now (the lowest index of those free and not waiting), or None."""
        for k, arm in enumerate(state.arms):
            if arm.left == 0 and not arm.waiting:
                return k
        return None

    def held(self, arm: ArmState) -> tuple[int, int]:
        """The cells ``arm`` holds (-1 for none)."""
        cells = self.tables.cells
        return cells[arm.origin], cells[arm.location]

    def held_by_others(self, state: GameState, k: int) -> set[int]:
        """The cells the arms other than ``k`` hold."""
        cells = self.tables.cells
        return {c for j, a in enumerate(state.arms) if j != k for c in (cells[a.origin], cells[a.location]) if c >= 0}

    def at_rest(self, arm: ArmState) -> ArmState:
        """``arm`` once its current activity has ended: free, standing where it ended."""
        return ArmState(arm.location, arm.location, self.activities.rest(arm.location), 0)

    def _conflicts(self, state: GameState, k: int, activity: int) -> bool:
        """Whether ``activity`` of arm ``k`` conflicts with another arm's current activity or
        with that arm standing where its activity ends."""
        rows, rests = self.tables.conflict_rows[k], self.tables.rests
        for j, other in enumerate(state.arms):
            if j != k:
                row = rows[j][activity]
                if row[other.activity] or row[rests[other.location]]:
                    return True
        return False

    def outcome(self, state: GameState, k: int, action: int) -> tuple[int, int, int, int]:
        """What ``action`` of arm ``k`` would start: (activity, end location, changed cell or
        -1, that cell's content after)."""
        location = state.arms[k].location
        here = self.tables.cells[location]
        return self.tables.outcomes[location][state.table[here] if here >= 0 else 0][action]

    def mask(self, state: GameState, k: int) -> np.ndarray:
        """(N + 4,) bool: the actions arm ``k`` may take now (see the module docstring)."""
        key = self._mask_key(state, k)
        known = self._masks.get(key)
        if known is None:
            known = self._build_mask(state, k, key)
        return known

    def options(self, state: GameState, k: int) -> tuple[int, ...]:
        """The actions :meth:`mask` allows arm ``k`` now, in increasing order."""
        key = self._mask_key(state, k)
        known = self._options.get(key)
        if known is None:
            self._build_mask(state, k, key)
            known = self._options[key]
        return known

    @staticmethod
    def _mask_key(state: GameState, k: int) -> tuple[object, ...]:
        # All the mask reads: the table, every arm's places and activity, which is busy or waits.
        return (k, state.table, *[(a.location, a.origin, a.activity, a.left > 0, a.waiting) for a in state.arms])

    def _build_mask(self, state: GameState, k: int, key: tuple[object, ...]) -> np.ndarray:
        tables = self.tables
        arms, table = state.arms, state.table
        arm = arms[k]
        location = arm.location
        here = tables.cells[location]
        content = table[here] if here >= 0 else 0
        outcomes = tables.outcomes[location][content]
        mask = list(tables.offered_rows[location][content])
        wait, home = tables.wait, tables.home
        n = len(table)
        if any(a.left > 0 for j, a in enumerate(arms) if j != k):
            mask[wait] = True
        else:  # waiting passes the turn to the next arm that decides, if it may do anything: act,
            # or wait in turn for an arm after it that may act (with two arms: if the other may act)
            waiting = ArmState(arm.location, arm.origin, arm.activity, arm.left, True, arm.cell, arm.content)
            after = GameState(table, arms[:k] + (waiting,) + arms[k + 1 :])
            nxt = self.turn(after)
            mask[wait] = nxt is not None and bool(self.options(after, nxt))
        blocked = self.held_by_others(state, k)
        if here >= 0 and content != Content.EMPTY and not any(mask[:n]):
            # Committed to this cell; if its work conflicts with another arm, it may back off.
            work = [a for a in range(n, wait - 1) if mask[a] and not self._conflicts(state, k, outcomes[a][0])]
            if not work:
                mask[:n] = tables.moves_from[location]
        for action in range(wait):
            if not mask[action]:
                continue
            if action < n and (action in blocked or table[action] == Content.EMPTY):
                mask[action] = False
                continue
            mask[action] = not self._conflicts(state, k, outcomes[action][0])
        if here >= 0 and not any(mask[:home]) and not mask[wait]:
            mask[home] = not self._conflicts(state, k, outcomes[home][0])
        out = np.array(mask, dtype=bool)
        out.flags.writeable = False  # shared by every caller that asks for this state
        self._masks[key] = out
        self._options[key] = tuple(a for a, m in enumerate(mask) if m)
        return out

    def decide(self, state: GameState, k: int, action: int) -> GameState:
        """Arm ``k`` starts ``action`` now (no time passes); LvibraError if it may not."""
        if self.turn(state) != k:
            raise LvibraError(f"arm {self.names[k]} is not free to decide now")
        if not 0 <= action < self.n_actions or not self.mask(state, k)[action]:
            what = self.action_name(action) if 0 <= action < self.n_actions else f"take action {action}"
            raise LvibraError(f"{self.names[k]} may not {what} now")
        return self._start(state, k, action)

    def _start(self, state: GameState, k: int, action: int) -> GameState:
        arms = state.arms
        arm = arms[k]
        tables = self.tables
        if action == tables.wait:
            new = _arm((arm.location, arm.origin, arm.activity, arm.left, True, arm.cell, arm.content))
        else:
            here = tables.cells[arm.location]
            activity, end, cell, content = tables.outcomes[arm.location][state.table[here] if here >= 0 else 0][action]
            new = _arm((end, arm.location, activity, tables.tick_list[k][activity], False, cell, content))
        return _game((state.table, arms[:k] + (new,) + arms[k + 1 :]))

    def advance(self, state: GameState) -> tuple[GameState, int]:
        """Time passes to the next activity end; returns the state then and the ticks passed.
        An arm whose activity ends applies its effect and rests; a waiting arm is free again."""
        busy = [a.left for a in state.arms if a.left > 0]
        if not busy:
            raise LvibraError("no arm is busy: time cannot pass")
        dt = min(busy)
        table = state.table
        rests = self.tables.rests
        ended = False
        arms = []
        for a in state.arms:
            if a.left == 0:
                arms.append(a)
            elif a.left == dt:  # it ends: its effect on the table, and it rests where it ended
                ended = True
                if a.cell >= 0:
                    table = table[: a.cell] + (a.content,) + table[a.cell + 1 :]
                arms.append(_arm((a.location, a.location, rests[a.location], 0, False, -1, 0)))
            else:
                arms.append(_arm((a.location, a.origin, a.activity, a.left - dt, a.waiting, a.cell, a.content)))
        if ended:  # a wait lasts until an activity ends
            arms = [_arm((a.location, a.origin, a.activity, a.left, False, -1, 0)) if a.waiting else a for a in arms]
        return _game((table, tuple(arms))), dt

    def decision_limit(self, max_decisions: int = 0) -> int:
        """The most decisions (waits count) a play may take: ``max_decisions``, or 2 x the
        arms x the layout's step limit when it is 0 (4 x for two arms)."""
        return max_decisions or 2 * self.n_arms * self.layout.step_limit

    def stop_reason(self, state: GameState, decisions: int, limit: int) -> str:
        """Why play cannot go on from ``state`` before the task is done ("" when it can): the
        decision limit is reached, or the arm on turn may do nothing (the arms' conflicts lock
        them)."""
        if self.done(state):
            return ""
        if decisions >= limit:
            return f"stopped after {limit} decisions"
        k = self.turn(state)
        if k is not None and not self.mask(state, k).any():
            return f"{self.names[k]} can do nothing: every action conflicts with another arm"
        return ""

    def settle(self, state: GameState) -> GameState:
        """The state with waits that can only block ended: when the arm whose turn it is may
        do nothing while others wait on it, their waits end and this arm waits."""
        k = self.turn(state)
        if k is None or not any(a.waiting for a in state.arms) or self.options(state, k):
            return state
        arms = tuple(a._replace(waiting=True) if j == k else a._replace(waiting=False) if a.waiting else a
                     for j, a in enumerate(state.arms))
        return GameState(state.table, arms)

    def step(self, state: GameState, action: int, checked: bool = True) -> tuple[GameState, int]:
        """The arm whose turn it is takes ``action``; time then passes until an arm may decide
        again or the task is done. Returns the state and the ticks passed. ``checked=False``
        skips the check that the action is allowed (for a caller that took it from
        :meth:`mask`)."""
        k = self.turn(state)
        if k is None:
            raise LvibraError("no arm is free to decide")
        state = self.decide(state, k, action) if checked else self._start(state, k, action)
        elapsed = 0
        while self.turn(state) is None:
            if self.done(state):
                return state, elapsed  # settle() leaves a state without a turn as it is
            state, dt = self.advance(state)
            elapsed += dt
        return self.settle(state), elapsed


def game_digest(team: Team) -> str:
    """SHA-256 of what the game's values depend on: the sampling period, every activity's
    duration of each arm and the conflict table of every pair."""
    shapes = " ".join(str(pair.table.shape) for pair in team.pairs)
    digest = hashlib.sha256(f"{team.period!r} {team.durations.shape} {shapes}".encode())
    digest.update(team.durations.astype("<i8").tobytes())
    for pair in team.pairs:
        digest.update(np.ascontiguousarray(pair.table, dtype=np.bool_).tobytes())
    return digest.hexdigest()
