"""The two-arm task: one table, two arms, a cooperative Markov game (paper section 7).

Each arm decides when it is free. It may move to a cell, assemble or clean at the cell it is
over (:class:`~lvibra.cell.layout.Layout`'s actions, with their effects), or **wait** until the
other arm's current activity ends. Both arms start at home, free, at time 0; when both are free
at the same moment arm 0 decides first, then arm 1, knowing arm 0's choice. Time advances from
one activity end to the next; an activity's effect on the table is applied when it ends.

Only actions that do something are offered: a move goes to a cell that holds something (P, PT
or T), assemble is offered only at a P and clean only at T or PT (the camera tells the agents
what lies where). An arm finishes what it went for: over a cell that still holds something it
cleans or assembles there (or waits), and moves on only from an empty cell, home or pack, or
when its work there conflicts with the other arm (it backs off). An arm over a cell that may do
nothing else, not even wait, may go **home** (the reverse of its home -> cell move), out of the
other arm's way.
Cleaning trash that blocks nothing stays a choice, as in the paper: going to a T is offered.

An arm may wait while the other is busy, or, when both are free, to let the other go first if
the other has something it may do; so the two never wait for each other. A wait also ends when
the arm waited on may do nothing while it waits (:meth:`Team.settle`): then they swap.

Two rules keep the arms apart:

* **holding**: an arm holds the cell it is over, and from the start of an activity the cells the
  activity starts and ends over, until it ends. No arm moves to a cell the other holds.
* **conflicts**: an activity may start only if it conflicts (:mod:`lvibra.motion.conflicts`)
  neither with the other arm's current activity nor with the other arm standing where that
  activity ends. The other arm's next choice is checked against this one in turn.

The objective is the **makespan**: the time the last piece is packed (the end of the assemble
after which no cell holds P or PT). Times are whole sampling periods (ticks), so sums are exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lvibra.cell.layout import ActionKind, Layout
from lvibra.cell.shared import SharedCellSpec, blame_arm
from lvibra.cell.table import Content, TableState
from lvibra.errors import CellSpecError, LvibraError, ParameterError
from lvibra.motion.conflicts import Activities, ConflictTable
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive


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
    """It waits for the other arm's activity to end."""
    cell: int = -1
    """The cell the activity changes when it ends (-1: none)."""
    content: int = 0
    """That cell's content afterwards."""


class GameState(NamedTuple):
    """The table and both arms; hashable, and free of absolute time."""

    table: tuple[int, ...]
    """Content digit of every cell."""
    arms: tuple[ArmState, ArmState]


def _arm(fields: tuple[int, int, int, int, bool, int, int]) -> ArmState:
    """An ArmState from all its fields, without NamedTuple's argument handling (hot paths)."""
    return tuple.__new__(ArmState, fields)  # type: ignore[no-any-return]


def _game(fields: tuple[tuple[int, ...], tuple[ArmState, ArmState]]) -> GameState:
    return tuple.__new__(GameState, fields)  # type: ignore[no-any-return]


_PIECE, _PIECE_TRASH = int(Content.PIECE), int(Content.PIECE_TRASH)


@dataclass(frozen=True)
class Team:
    """Two arms on one grid: their motion models and conflict table, and the game's rules."""

    names: tuple[str, str]
    models: tuple[MotionModel, MotionModel]
    conflicts: ConflictTable

    def __post_init__(self) -> None:
        a, b = self.models
        if (a.rows, a.cols) != (b.rows, b.cols) or a.period != b.period:
            raise LvibraError("the two arms' motion models must share one grid and one sampling period")
        object.__setattr__(self, "_layout", a.layout)
        acts = Activities(a.layout)
        object.__setattr__(self, "_activities", acts)
        ticks = [np.array([_ticks(acts.primitive(m, i), m.period) for i in range(acts.n)]) for m in self.models]
        durations = np.stack(ticks)
        durations.flags.writeable = False
        object.__setattr__(self, "_ticks", durations)
        # Plain Python copies of what the game's hot paths read (numpy scalars are slow there).
        object.__setattr__(self, "_tick_list", tuple(tuple(int(t) for t in row) for row in durations))
        object.__setattr__(self, "_conflict_rows", tuple(tuple(bool(c) for c in row) for row in self.conflicts.table))
        object.__setattr__(self, "_wait", a.layout.n_actions + 1)
        object.__setattr__(self, "_home", a.layout.n_actions)
        self._tabulate()

    @property
    def layout(self) -> Layout:
        """Each arm's encoding of locations and actions (both share the grid)."""
        return self._layout  # type: ignore[attr-defined, no-any-return]

    @property
    def activities(self) -> Activities:
        """Each arm's encoding of activities."""
        return self._activities  # type: ignore[attr-defined, no-any-return]

    @property
    def period(self) -> float:
        """One tick [s]."""
        return self.models[0].period

    @property
    def home_action(self) -> int:
        """The index of going home from a cell (after the Layout's actions: N + 2)."""
        return self._home  # type: ignore[attr-defined, no-any-return]

    @property
    def wait_action(self) -> int:
        """The index of wait (N + 3)."""
        return self._wait  # type: ignore[attr-defined, no-any-return]

    @property
    def n_actions(self) -> int:
        """Actions per arm: the Layout's N + 2, home and wait."""
        return self.layout.n_actions + 2

    def exclusive(self, arm: int) -> np.ndarray:
        """(A,) bool: the activities of ``arm`` during which the other arm can only stand
        still (they conflict with each of its moving activities)."""
        rests = np.arange(self.activities.n) < self.layout.n_locations
        table = self.conflicts.table
        return np.asarray(table[:, ~rests].all(axis=1) if arm == 0 else table[~rests, :].all(axis=0))

    @property
    def durations(self) -> np.ndarray:
        """(2, A) ticks of every activity of each arm (0 for a rest); read-only."""
        return self._ticks  # type: ignore[attr-defined, no-any-return]

    def ticks(self, arm: int, activity: int) -> int:
        """Duration of ``activity`` of ``arm`` in ticks."""
        return self._tick_list[arm][activity]  # type: ignore[attr-defined, no-any-return]

    def seconds(self, ticks: int) -> float:
        """``ticks`` in seconds."""
        return round(ticks * self.period, 9)

    def action_name(self, action: int) -> str:
        """``"move c3"``, ``"assemble"``, ``"clean"`` or ``"wait"``."""
        if action >= self.layout.n_actions:
            return "wait" if action == self.wait_action else "move home"
        return self.layout.action_name(action)

    # --- states -------------------------------------------------------------------------

    def start(self, table: TableState) -> GameState:
        """Both arms at home, free, over ``table``."""
        if len(table.cells) != self.layout.n_cells:
            raise LvibraError(f"table {table} has {len(table.cells)} cells but the grid has {self.layout.n_cells}")
        home = self.layout.home_location
        arm = ArmState(home, home, self.activities.rest(home), 0)
        return GameState(tuple(int(c) for c in table.cells), (arm, arm))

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
        """The arm that decides now (the lower index when both are free), or None."""
        first, second = state.arms
        if first.left == 0 and not first.waiting:
            return 0
        if second.left == 0 and not second.waiting:
            return 1
        return None

    def held(self, arm: ArmState) -> tuple[int, int]:
        """The cells ``arm`` holds (-1 for none)."""
        cells = self._cells  # type: ignore[attr-defined]
        return cells[arm.origin], cells[arm.location]

    def at_rest(self, arm: ArmState) -> ArmState:
        """``arm`` once its current activity has ended: free, standing where it ended."""
        return ArmState(arm.location, arm.location, self.activities.rest(arm.location), 0)

    def _conflicts(self, k: int, activity: int, other: ArmState) -> bool:
        rows = self._conflict_rows  # type: ignore[attr-defined]
        rest = self._rests[other.location]  # type: ignore[attr-defined]
        if k == 0:
            row = rows[activity]
            return row[other.activity] or row[rest]  # type: ignore[no-any-return]
        return rows[other.activity][activity] or rows[rest][activity]  # type: ignore[no-any-return]

    def outcome(self, state: GameState, k: int, action: int) -> tuple[int, int, int, int]:
        """What ``action`` of arm ``k`` would start: (activity, end location, changed cell or
        -1, that cell's content after)."""
        location = state.arms[k].location
        here = self._cells[location]  # type: ignore[attr-defined]
        return self._outcomes[location][state.table[here] if here >= 0 else 0][action]  # type: ignore[attr-defined]

    def _tabulate(self) -> None:
        """Every (location, content of its cell, action) -> outcome, and which are offered."""
        layout, acts = self.layout, self.activities
        outcomes, offered = [], []
        for location in range(layout.n_locations):
            here = layout.cell_at(location)
            rows, masks = [], []
            for content in range(4):
                cells = [Content.EMPTY] * layout.n_cells
                if here >= 0:
                    cells[here] = Content(content)
                table = TableState(layout.rows, layout.cols, tuple(cells))
                row, mask = [], np.zeros(self.n_actions, dtype=bool)
                for action in range(layout.n_actions):
                    o = layout.apply(location, table, action)
                    cell = o.cell if o.valid and o.kind is not ActionKind.MOVE else -1
                    row.append((acts.of(location, o), o.location, cell, int(o.table.cells[cell]) if cell >= 0 else 0))
                    if o.kind is ActionKind.MOVE:  # on from an empty cell, home or pack only
                        useful = here < 0 or content == Content.EMPTY
                    else:
                        useful = o.kind is ActionKind.ASSEMBLE or \
                            (o.kind is ActionKind.CLEAN and content in (Content.TRASH, Content.PIECE_TRASH))
                    mask[action] = o.valid and useful
                # Home from a cell: the reverse of home -> cell, the same swept volume and time.
                home = layout.home_location
                row.append((acts.move(home, here) if here >= 0 else acts.rest(location), home, -1, 0))
                mask[self.home_action] = False  # offered only to an arm that can do nothing else
                rows.append(row)
                masks.append(mask)
            outcomes.append(rows)
            offered.append(masks)
        object.__setattr__(self, "_outcomes", outcomes)
        object.__setattr__(self, "_offered", offered)
        object.__setattr__(self, "_masks", {})
        object.__setattr__(self, "_options", {})
        object.__setattr__(self, "_cells", tuple(layout.cell_at(loc) for loc in range(layout.n_locations)))
        object.__setattr__(self, "_rests", tuple(acts.rest(loc) for loc in range(layout.n_locations)))
        object.__setattr__(self, "_moves_from", tuple(tuple(bool(v) for v in layout.valid_mask(loc)[: layout.n_cells])
                                                      for loc in range(layout.n_locations)))
        object.__setattr__(self, "_offered_rows", tuple(tuple(tuple(bool(v) for v in m) for m in masks) for masks in offered))

    def mask(self, state: GameState, k: int) -> np.ndarray:
        """(N + 4,) bool: the actions arm ``k`` may take now (see the module docstring)."""
        key = self._mask_key(state, k)
        known = self._masks.get(key)  # type: ignore[attr-defined]
        if known is None:
            known = self._build_mask(state, k, key)
        return known  # type: ignore[no-any-return]

    def options(self, state: GameState, k: int) -> tuple[int, ...]:
        """The actions :meth:`mask` allows arm ``k`` now, in increasing order."""
        key = self._mask_key(state, k)
        known = self._options.get(key)  # type: ignore[attr-defined]
        if known is None:
            self._build_mask(state, k, key)
            known = self._options[key]  # type: ignore[attr-defined]
        return known  # type: ignore[no-any-return]

    @staticmethod
    def _mask_key(state: GameState, k: int) -> tuple[object, ...]:
        # All the mask reads: the table, both arms' places and activities, which is busy or waits.
        arm, other = state.arms[k], state.arms[1 - k]
        return (k, arm.location, arm.origin, arm.activity, arm.left > 0, other.location, other.origin,
                other.activity, other.left > 0, other.waiting, state.table)

    def _build_mask(self, state: GameState, k: int, key: tuple[object, ...]) -> np.ndarray:
        arm, other = state.arms[k], state.arms[1 - k]
        table = state.table
        location = arm.location
        here = self._cells[location]  # type: ignore[attr-defined]
        content = table[here] if here >= 0 else 0
        outcomes = self._outcomes[location][content]  # type: ignore[attr-defined]
        mask = list(self._offered_rows[location][content])  # type: ignore[attr-defined]
        wait, home = self._wait, self._home  # type: ignore[attr-defined]
        n = len(table)
        if other.left > 0:
            mask[wait] = True
        elif not other.waiting:  # the other decides next: waiting passes it the turn, if it can act
            waiting = ArmState(arm.location, arm.origin, arm.activity, arm.left, True, arm.cell, arm.content)
            after = GameState(table, (waiting, other) if k == 0 else (other, waiting))
            mask[wait] = any(a < wait for a in self.options(after, 1 - k))
        cells = self._cells  # type: ignore[attr-defined]
        blocked = (cells[other.origin], cells[other.location])
        if here >= 0 and content != Content.EMPTY and not any(mask[:n]):
            # Committed to this cell; if its work conflicts with the other arm, it may back off.
            work = [a for a in range(n, wait - 1) if mask[a] and not self._conflicts(k, outcomes[a][0], other)]
            if not work:
                mask[:n] = self._moves_from[location]  # type: ignore[attr-defined]
        for action in range(wait):
            if not mask[action]:
                continue
            if action < n and (action in blocked or table[action] == Content.EMPTY):
                mask[action] = False
                continue
            mask[action] = not self._conflicts(k, outcomes[action][0], other)
        if here >= 0 and not any(mask[:home]) and not mask[wait]:
            mask[home] = not self._conflicts(k, outcomes[home][0], other)
        out = np.array(mask, dtype=bool)
        out.flags.writeable = False  # shared by every caller that asks for this state
        self._masks[key] = out  # type: ignore[attr-defined]
        self._options[key] = tuple(a for a, m in enumerate(mask) if m)  # type: ignore[attr-defined]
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
        if action == self._wait:  # type: ignore[attr-defined]
            new = _arm((arm.location, arm.origin, arm.activity, arm.left, True, arm.cell, arm.content))
        else:
            here = self._cells[arm.location]  # type: ignore[attr-defined]
            activity, end, cell, content = \
                self._outcomes[arm.location][state.table[here] if here >= 0 else 0][action]  # type: ignore[attr-defined]
            new = _arm((end, arm.location, activity, self._tick_list[k][activity], False, cell, content))  # type: ignore[attr-defined]
        return _game((state.table, (new, arms[1]) if k == 0 else (arms[0], new)))

    def advance(self, state: GameState) -> tuple[GameState, int]:
        """Time passes to the next activity end; returns the state then and the ticks passed.
        An arm whose activity ends applies its effect and rests; a waiting arm is free again."""
        first, second = state.arms
        if first.left > 0:
            dt = first.left if second.left == 0 or first.left <= second.left else second.left
        elif second.left > 0:
            dt = second.left
        else:
            raise LvibraError("no arm is busy: time cannot pass")
        table = state.table
        rests = self._rests  # type: ignore[attr-defined]
        ended = False
        arms = []
        for a in (first, second):
            if a.left == 0:
                arms.append(a)
            elif a.left == dt:  # it ends: its effect on the table, and it rests where it ended
                ended = True
                if a.cell >= 0:
                    table = table[: a.cell] + (a.content,) + table[a.cell + 1 :]
                arms.append(_arm((a.location, a.location, rests[a.location], 0, False, -1, 0)))
            else:
                arms.append(_arm((a.location, a.origin, a.activity, a.left - dt, a.waiting, a.cell, a.content)))
        if ended:  # a wait lasts until the other arm's activity ends
            arms = [_arm((a.location, a.origin, a.activity, a.left, False, -1, 0)) if a.waiting else a for a in arms]
        return _game((table, (arms[0], arms[1]))), dt

    def decision_limit(self, max_decisions: int = 0) -> int:
        """The most decisions (waits count) a play may take: ``max_decisions``, or 4 x the
        layout's step limit when it is 0."""
        return max_decisions or 4 * self.layout.step_limit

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
            return f"{self.names[k]} can do nothing: every action conflicts with the other arm"
        return ""

    def settle(self, state: GameState) -> GameState:
        """The state with a wait that can only block ended: when the arm whose turn it is may
        do nothing while the other waits on it, the other's wait ends and this arm waits."""
        k = self.turn(state)
        if k is None or not state.arms[1 - k].waiting or self.options(state, k):
            return state
        mine, other = state.arms[k], state.arms[1 - k]
        arms = (mine._replace(waiting=True), other._replace(waiting=False))
        return GameState(state.table, arms if k == 0 else (arms[1], arms[0]))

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


def build_team(spec: SharedCellSpec, cache: bool = True) -> Team:
    """The two-arm game of a shared cell: each arm's motion model (as a single-arm cell, built
    or read from the cache) and their conflict table (likewise)."""
    from lvibra.motion.build import build_motion_model
    from lvibra.motion.conflicts import build_conflicts

    if not isinstance(spec, SharedCellSpec):
        raise ParameterError("spec", f"must be a SharedCellSpec (lvibra.load_shared_cell(...)), not {type(spec).__name__}")
    cells = spec.arm_cells
    models = []
    for k, cell in enumerate(cells):
        try:
            models.append(build_motion_model(cell, cache=cache))
        except CellSpecError as exc:
            raise blame_arm(exc, k) from None
        except LvibraError as exc:
            raise LvibraError(f"arm {spec.arms[k].name} (arms[{k}]): {exc}") from None
    pair = (models[0], models[1])
    return Team((spec.arm_names[0], spec.arm_names[1]), pair,
                build_conflicts((cells[0], cells[1]), pair, (spec.arm_names[0], spec.arm_names[1]), cache=cache))


def _ticks(primitive: Primitive | None, period: float) -> int:
    return 0 if primitive is None else round(primitive.duration / period)
