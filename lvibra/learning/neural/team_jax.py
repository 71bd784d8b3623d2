"""The game of the arms of :mod:`lvibra.task.game` (any number of arms) as pure JAX functions,
for a learner that steps thousands of games at once inside ``jax.jit``, with no Python per
step. The number of arms is static: it is read from the arrays' shapes, and the rules unroll
over the arms at trace time (one compilation per grid and number of arms).

:class:`JaxTeam` holds, as fixed arrays, everything :class:`~lvibra.task.game.Team` reads
in its hot paths (its outcome and offered tables, the arms' durations, the conflict table);
:class:`JaxState` is a :class:`~lvibra.task.game.GameState` as arrays. :func:`start`,
:func:`turn`, :func:`mask`, :func:`step`, :func:`settle` and :func:`done` are Team's rules
restated on them, and agree exactly with Team (``tests/learning/test_team_jax.py``). Team
stays the owner of the rules; this module only reads its tables.

Every function is pure and traceable: :func:`jax.jit` it, and :func:`jax.vmap` it over states
with a leading batch axis (the team is shared, ``in_axes=None``). The ``batched_*`` functions
are those, ready made. Only this module imports jax.

A mask is computed as the bits of one int32 (bit a: action a) and only unpacked by
:func:`mask`: per game a few scalar gathers instead of a row each, some 4x faster vmapped on a
CPU. That bounds the grid to 27 cells (31 actions per arm); :meth:`JaxTeam.of` refuses more.
Arrays are shaped by the grid, so a batch holds games of one grid; one compilation per grid.

Why :func:`step` advances time at most once: after a decision the loop of
:meth:`Team.step` advances only while no arm may decide, that is while each arm is busy or
waiting. One advance ends the activities with the fewest ticks left, and an arm whose activity
ends is free and no longer waits, so an arm may decide after it. Hence 0 advances (an arm is
free at once) or 1, never a loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from lvibra.cell.table import IS_PIECE, N_CONTENTS, Content
from lvibra.errors import LvibraError
from lvibra.task.game import ArmState, GameState, Team

_EMPTY = int(Content.EMPTY)
_MOST_BITS = 31
"""Most actions per arm: a mask is kept in the bits of an int32 (bit 31 left alone, the sign)."""


def _bits(flags: np.ndarray, axis: int = -1) -> np.ndarray:
    """The int32 whose bit i is ``flags[..., i]`` along ``axis``."""
    flags = np.moveaxis(np.asarray(flags, dtype=bool), axis, -1)
    return (flags.astype(np.int64) << np.arange(flags.shape[-1])).sum(axis=-1).astype(np.int32)


class JaxTeam(NamedTuple):
    """The rules' fixed arrays, read from a :class:`Team` (a pytree: pass it to jitted
    functions as an argument, ``in_axes=None`` under vmap). L locations, N cells, A activities
    per arm; actions ``0 .. N+3`` are Team's (moves, assemble, clean, home, wait)."""

    activity: jax.Array
    """(L, 4, N + 4) int: the activity an action starts, by location and content of the cell
    there (0 off the grid); the wait column is a rest, never started (a wait keeps the arm's
    activity)."""
    end: jax.Array
    """(L, 4, N + 4) int: where that activity ends (a location)."""
    cell: jax.Array
    """(L, 4, N + 4) int: the cell it changes when it ends (-1: none)."""
    content: jax.Array
    """(L, 4, N + 4) int: that cell's content digit afterwards."""
    offered: jax.Array
    """(L, 4) int, bit a for action a: the actions offered before the rules about the other arms."""
    conflicts: jax.Array
    """(K, K, L, 4, A) int, bit a for action a < N + 3: ``conflicts[k, j, l, c, b]``, the
    actions of arm k at location l over content c whose activity conflicts with arm j's
    activity b (the conflict table of the pair, from arm k's side; 0 for j = k)."""
    ticks: jax.Array
    """(K, A) int: each arm's duration of every activity in ticks (0 for a rest)."""
    rests: jax.Array
    """(L,) int: the rest activity at every location."""
    cells: jax.Array
    """(L,) int: the cell held at every location (-1 at home and pack)."""
    moves_from: jax.Array
    """(L,) int, bit j for cell j: the cells a move from each location can go to (a back-off's
    moves)."""
    home: jax.Array
    """() int: the home location, where every arm starts."""

    @classmethod
    def of(cls, team: Team) -> JaxTeam:
        """The arrays of ``team``'s rules. Team owns the tables (its private hot-path copies
        are read here, so there is one statement of what an action does)."""
        outcomes = np.array(team.tables.outcomes, dtype=np.int32)
        n_locations, n_cells = team.layout.n_locations, team.layout.n_cells
        rests = np.array(team.tables.rests, dtype=np.int32)
        # A wait column, so that an action indexes the tables directly: a rest where it stands.
        wait = np.zeros((n_locations, N_CONTENTS, 1, 4), dtype=np.int32)
        wait[..., 0] = rests[:, None, None]
        wait[..., 1] = np.arange(n_locations)[:, None, None]
        wait[..., 2] = -1
        outcomes = np.concatenate([outcomes, wait], axis=2)
        if team.n_actions > _MOST_BITS:
            raise LvibraError(f"a grid of {n_cells} cells has {team.n_actions} actions per arm; the JAX game keeps a "
                              f"mask in the bits of an int32 and takes at most {_MOST_BITS} (at most {_MOST_BITS - 4} cells)")
        started = outcomes[:, :, : team.wait_action, 0]  # (L, 4, N + 3): a wait starts nothing
        arms = range(team.n_arms)
        # Every arm as "mine against theirs", against every other arm (nothing against itself).
        blank = np.zeros((n_locations, N_CONTENTS, team.activities.n), dtype=np.int32)
        conflicts = np.stack([np.stack([blank if j == k else
                                        _bits(np.asarray(team.conflict_table(k, j), dtype=bool)[started], axis=2)
                                        for j in arms]) for k in arms])
        return cls(
            activity=jnp.asarray(outcomes[..., 0]),
            end=jnp.asarray(outcomes[..., 1]),
            cell=jnp.asarray(outcomes[..., 2]),
            content=jnp.asarray(outcomes[..., 3]),
            offered=jnp.asarray(_bits(np.array(team.tables.offered_rows, dtype=np.bool_), axis=2)),
            conflicts=jnp.asarray(conflicts),
            ticks=jnp.asarray(team.durations, dtype=jnp.int32),
            rests=jnp.asarray(rests),
            cells=jnp.asarray(np.array(team.tables.cells, dtype=np.int32)),
            moves_from=jnp.asarray(_bits(np.array(team.tables.moves_from, dtype=np.bool_).reshape(n_locations, n_cells))),
            home=jnp.asarray(team.layout.home_location, dtype=jnp.int32),
        )

    @property
    def n_cells(self) -> int:
        """N, the cells of the grid (static: read from an array's shape)."""
        return int(self.activity.shape[2]) - 4

    @property
    def n_arms(self) -> int:
        """K, the arms (static: read from an array's shape)."""
        return int(self.ticks.shape[0])

    @property
    def n_actions(self) -> int:
        """Actions per arm, N + 4 (Team.n_actions)."""
        return int(self.activity.shape[2])

    @property
    def home_action(self) -> int:
        """Index of going home from a cell, N + 2 (Team.home_action)."""
        return self.n_actions - 2

    @property
    def wait_action(self) -> int:
        """Index of wait, N + 3 (Team.wait_action)."""
        return self.n_actions - 1


class JaxState(NamedTuple):
    """A :class:`GameState` as arrays (a pytree; a batch has a leading axis on every field).
    Arm ``k``'s :class:`ArmState` is entry ``k`` of the (K,) fields; ints are int32."""

    table: jax.Array
    """(N,) int: every cell's content digit."""
    location: jax.Array
    """(K,) int: where each arm is, or where its current activity ends."""
    origin: jax.Array
    """(K,) int: where its current activity started."""
    activity: jax.Array
    """(K,) int: its current activity (a rest when idle or waiting)."""
    left: jax.Array
    """(K,) int: ticks until that activity ends (0: free)."""
    waiting: jax.Array
    """(K,) bool: it waits for another arm's activity to end."""
    cell: jax.Array
    """(K,) int: the cell its activity changes when it ends (-1: none)."""
    content: jax.Array
    """(K,) int: that cell's content afterwards."""


# --- converters (plain Python side, for tests and for seeding a batch) ----------------------

def _numpy_batch(states: Sequence[GameState]) -> JaxState:
    """The fields of a batch as numpy arrays (one transfer to the device afterwards, not one
    per field: a small transfer costs more than building the array)."""
    tables = np.array([s.table for s in states], dtype=np.int32).reshape(len(states), -1)
    n_arms = len(states[0].arms) if states else 0
    arms = np.array([s.arms for s in states], dtype=np.int32).reshape(len(states), n_arms, len(ArmState._fields))
    fields = [arms[:, :, i] for i in range(arms.shape[2])]
    fields[4] = fields[4].astype(bool)
    return JaxState(tables, *fields)  # type: ignore[arg-type]


def stack(states: Sequence[GameState]) -> JaxState:
    """The batch of ``states``: every field with a leading axis of ``len(states)``."""
    return jax.device_put(_numpy_batch(states))  # type: ignore[no-any-return]


def _games(fields: Sequence[np.ndarray]) -> list[GameState]:
    """The GameStates of a batch's fields as numpy arrays, with plain Python values."""
    table = fields[0].tolist()
    arms = np.stack([f.astype(np.int64) for f in fields[1:]], axis=-1).tolist()
    out = []
    for digits, each in zip(table, arms, strict=True):
        out.append(GameState(tuple(digits), tuple(ArmState(at, o, act, left, bool(w), c, x)
                                                  for at, o, act, left, w, c, x in each)))
    return out


def unstack(jstate: JaxState) -> list[GameState]:
    """The GameStates of a batch (the inverse of :func:`stack`)."""
    return _games([np.asarray(f) for f in jax.device_get(jstate)])


def to_jax(state: GameState) -> JaxState:
    """One GameState as arrays (no batch axis), numpy ones: jitted functions take them as they
    are, and for a single state a transfer to the device costs more than the call it feeds."""
    return JaxState(*(f[0] for f in _numpy_batch([state])))


def from_jax(jstate: JaxState) -> GameState:
    """The GameState of one unbatched :class:`JaxState`."""
    return _games([np.asarray(f)[None] for f in jax.device_get(jstate)])[0]


# --- the rules --------------------------------------------------------------------------

def start(jt: JaxTeam, table: ArrayLike) -> JaxState:
    """Every arm at home, free, over ``table`` ((N,) content digits); :meth:`Team.start`."""
    n = jt.n_arms
    home = jnp.full(n, jt.home, dtype=jnp.int32)
    return JaxState(table=jnp.asarray(table, dtype=jnp.int32), location=home, origin=home,
                    activity=jt.rests[home], left=jnp.zeros(n, jnp.int32), waiting=jnp.zeros(n, bool),
                    cell=jnp.full(n, -1, jnp.int32), content=jnp.zeros(n, jnp.int32))


def random_table(key: jax.Array, n_cells: int, shape: tuple[int, ...] = ()) -> jax.Array:
    """(*shape, N) int: tables drawn uniformly among those with a piece (P or PT), the
    distribution of drawing every cell uniformly and drawing again while no cell holds one.

    Drawn without a loop (a redraw would be a ``while_loop`` that a vmapped batch runs for its
    unluckiest game): the first cell with a piece is i with probability proportional to
    ``(1 - p)^i p``, p a cell's chance of a piece; the cells before it hold none, the cells
    after it anything."""
    pieces, others = np.flatnonzero(IS_PIECE), np.flatnonzero(~IS_PIECE)
    p = len(pieces) / N_CONTENTS
    first_key, digit_key = jax.random.split(key)
    first = jax.random.categorical(first_key, jnp.arange(n_cells) * np.log1p(-p) + np.log(p), shape=shape)
    digits = jax.random.randint(digit_key, (*shape, n_cells), 0, N_CONTENTS, dtype=jnp.int32)
    index, first = jnp.arange(n_cells), first[..., None]
    # A uniform digit, folded onto the pieces or the others (each half of the 4 contents).
    return jnp.where(index < first, jnp.asarray(others)[digits % len(others)],
                     jnp.where(index == first, jnp.asarray(pieces)[digits % len(pieces)], digits)).astype(jnp.int32)


def random_start(jt: JaxTeam, key: jax.Array) -> JaxState:
    """:func:`start` over a table of :func:`random_table`."""
    return start(jt, random_table(key, jt.n_cells))


def done(state: JaxState) -> jax.Array:
    """() bool: no cell holds a piece (P or PT); :meth:`Team.done`."""
    return ~jnp.any(jnp.asarray(IS_PIECE)[state.table])


def turn(state: JaxState) -> jax.Array:
    """() int: the arm that decides now (the lowest index of those free), -1 for none;
    :meth:`Team.turn` (None there)."""
    free = (state.left == 0) & ~state.waiting
    k = jnp.asarray(-1, dtype=jnp.int32)
    for j in reversed(range(free.shape[0])):
        k = jnp.where(free[j], j, k)
    return k.astype(jnp.int32)


def _of(field: jax.Array, k: jax.Array) -> jax.Array:
    """Entry ``k`` of a (K,) arm field: selects, cheaper than a gather once vmapped."""
    out = field[-1]
    for j in reversed(range(field.shape[0] - 1)):
        out = jnp.where(k == j, field[j], out)
    return out


def _put(field: jax.Array, k: jax.Array, value: ArrayLike) -> jax.Array:
    """A (K,) arm field with entry ``k`` set to ``value`` (a select, not a scatter)."""
    return jnp.where(jnp.arange(field.shape[0]) == k, value, field)


def _content_here(jt: JaxTeam, table: jax.Array, location: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The cell at ``location`` (-1 off the grid) and its content (0 off the grid, as Team)."""
    here = jt.cells[location]
    return here, jnp.where(here >= 0, table[jnp.maximum(here, 0)], _EMPTY)


def _bit(index: jax.Array) -> jax.Array:
    """The int32 with bit ``index`` set, 0 for a negative index (no cell)."""
    return jnp.where(index >= 0, jnp.left_shift(1, jnp.maximum(index, 0)), 0)


def _arm_mask(jt: JaxTeam, state: JaxState, k: jax.Array, pass_ok: jax.Array) -> jax.Array:
    """:meth:`Team._build_mask` of arm ``k`` as the bits of an int32 (bit a: action a), given
    ``pass_ok``: whether, were this arm to wait with no arm busy, the next arm on turn could do
    anything (the one rule that needs another arm's own mask). Bits rather than (N + 4,)
    bools: a handful of scalar gathers per game instead of a row each, which is what a vmapped
    mask costs."""
    n, home, wait = jt.n_cells, jt.home_action, jt.wait_action
    moves, work = (1 << n) - 1, 0b11 << n  # the move bits; assemble and clean
    location = _of(state.location, k)
    here, content = _content_here(jt, state.table, location)
    offered = jt.offered[location, content]
    # Neither with another arm's current activity nor with it standing where that ends; no
    # cell another arm holds.
    conflict, held = jnp.int32(0), jnp.int32(0)
    other_busy = jnp.asarray(False)
    for j in range(jt.n_arms):
        me = jnp.asarray(j) == k
        against = (jt.conflicts[k, j, location, content, state.activity[j]]
                   | jt.conflicts[k, j, location, content, jt.rests[state.location[j]]])
        conflict = conflict | jnp.where(me, 0, against)
        held = held | jnp.where(me, 0, _bit(jt.cells[state.origin[j]]) | _bit(jt.cells[state.location[j]]))
        other_busy = other_busy | (~me & (state.left[j] > 0))
    wait_ok = other_busy | pass_ok
    # Committed to a cell that still holds something: it backs off only if its work conflicts.
    committed = (here >= 0) & (content != _EMPTY) & (offered & moves == 0)
    back_off = committed & (offered & ~conflict & work == 0)
    mask = jnp.where(back_off, offered & ~moves | jt.moves_from[location], offered)
    empty = jnp.sum(jnp.where(state.table == _EMPTY, jnp.left_shift(1, jnp.arange(n)), 0))
    mask = mask & ~((held | empty) & moves) & ~conflict  # conflict has no wait bit: waits never conflict
    mask = mask & ~(1 << wait) | jnp.where(wait_ok, 1 << wait, 0)
    # Home only for an arm over a cell that may do nothing else, not even wait.
    may_go_home = (here >= 0) & (mask & ((1 << home) - 1) == 0) & ~wait_ok
    go_home = jnp.where(may_go_home, ~conflict, mask) & (1 << home)
    return mask & ~(1 << home) | go_home


def _mask_bits(jt: JaxTeam, state: JaxState, k: jax.Array, depth: int | None = None) -> jax.Array:
    """:func:`mask` as the bits of an int32. Team's wait rule asks, when no arm is busy,
    whether the next arm on turn could do anything once this one waits: that arm's mask with
    this one waiting, whose own wait rule asks the same of the arm after it; unrolled over the
    arms (``depth`` levels, one per other arm), ending where every arm waits."""
    depth = jt.n_arms - 1 if depth is None else depth
    if depth == 0:
        return _arm_mask(jt, state, k, jnp.asarray(False))
    passed = state._replace(waiting=_put(state.waiting, k, True))
    nxt = turn(passed)
    pass_ok = (nxt >= 0) & (_mask_bits(jt, passed, jnp.maximum(nxt, 0), depth - 1) != 0)
    return _arm_mask(jt, state, k, pass_ok)


def mask(jt: JaxTeam, state: JaxState, k: ArrayLike) -> jax.Array:
    """(N + 4,) bool: the actions arm ``k`` may take now; :meth:`Team.mask` (its wait rule:
    :func:`_mask_bits`)."""
    bits = _mask_bits(jt, state, jnp.asarray(k, dtype=jnp.int32))
    return (jnp.right_shift(bits, jnp.arange(jt.n_actions)) & 1) == 1


def _start(jt: JaxTeam, state: JaxState, k: jax.Array, action: jax.Array) -> JaxState:
    """Arm ``k`` starts ``action`` now, no time passing (Team._start, unchecked)."""
    location = _of(state.location, k)
    _, content = _content_here(jt, state.table, location)
    a = jnp.clip(action, 0, jt.n_actions - 1)
    activity = jt.activity[location, content, a]
    is_wait = action == jt.wait_action

    def put(field: jax.Array, value: jax.Array) -> jax.Array:
        # A wait changes only the flag. (A scatter: here it ran faster vmapped than _put's select.)
        return field.at[k].set(jnp.where(is_wait, field[k], value))

    return state._replace(
        location=put(state.location, jt.end[location, content, a]), origin=put(state.origin, location),
        activity=put(state.activity, activity), left=put(state.left, jt.ticks[k, activity]),
        waiting=state.waiting.at[k].set(is_wait), cell=put(state.cell, jt.cell[location, content, a]),
        content=put(state.content, jt.content[location, content, a]))


def _advance(jt: JaxTeam, state: JaxState) -> tuple[JaxState, jax.Array]:
    """:meth:`Team.advance`: to the next activity end; the state then and the ticks passed
    (meaningless when no arm is busy, where Team raises)."""
    busy = state.left > 0
    dt = jnp.min(jnp.where(busy, state.left, jnp.iinfo(state.left.dtype).max))
    ends = busy & (state.left == dt)
    table = state.table
    index = jnp.arange(table.shape[0])
    for a in range(state.left.shape[0]):  # arm 0's effect first, as Team applies them (-1 matches no cell)
        table = jnp.where(ends[a] & (index == state.cell[a]), state.content[a], table)
    # An ended activity rests where it ended; a wait lasts until an activity ends.
    clear = ends | (jnp.any(ends) & state.waiting)
    return JaxState(
        table=table, location=state.location, origin=jnp.where(ends, state.location, state.origin),
        activity=jnp.where(ends, jt.rests[state.location], state.activity),
        left=jnp.where(busy, state.left - dt, state.left), waiting=state.waiting & ~clear,
        cell=jnp.where(clear, -1, state.cell), content=jnp.where(clear, 0, state.content)), dt


def settle(jt: JaxTeam, state: JaxState) -> JaxState:
    """:meth:`Team.settle`: when the arm on turn may do nothing while others wait on it, their
    waits end and this arm waits."""
    k = turn(state)
    kk = jnp.maximum(k, 0)
    swap = (k >= 0) & jnp.any(state.waiting) & (_mask_bits(jt, state, kk) == 0)
    return state._replace(waiting=jnp.where(swap, jnp.arange(state.waiting.shape[0]) == kk, state.waiting))


def _where(condition: jax.Array, yes: JaxState, no: JaxState) -> JaxState:
    return JaxState(*(jnp.where(condition, a, b) for a, b in zip(yes, no, strict=True)))


def step(jt: JaxTeam, state: JaxState, action: ArrayLike) -> tuple[JaxState, jax.Array, jax.Array]:
    """The arm on turn takes ``action``; time passes until an arm may decide or the task is
    done; then :func:`settle`. Returns (state, ticks passed, done): :meth:`Team.step` with
    ``checked=False`` (the action is not checked against :func:`mask`; outside
    ``[0, N + 4)`` it is undefined).

    Where Team raises, ``state`` comes back as it is and no time passes: no arm may decide
    (its turn is -1), or a wait that :func:`mask` does not allow leaves both arms waiting and
    neither busy."""
    action = jnp.asarray(action, dtype=jnp.int32)
    k = turn(state)
    started = _start(jt, state, jnp.maximum(k, 0), action)
    held_up = (turn(started) < 0) & ~done(started)
    busy = jnp.any(started.left > 0)
    raises = (k < 0) | (held_up & ~busy)
    advanced, dt = _advance(jt, started)
    after = _where(raises, state, settle(jt, _where(held_up & busy, advanced, started)))
    return after, jnp.where(held_up & busy & ~raises, dt, 0), done(after)


batched_start = jax.jit(jax.vmap(start, in_axes=(None, 0)))
"""(team, (B, N) tables) -> a batch of B start states."""
batched_random_start = jax.jit(jax.vmap(random_start, in_axes=(None, 0)))
"""(team, (B,) keys, e.g. ``jax.random.split(key, B)``) -> B start states over random piece
tables (without splitting keys: ``batched_start(team, random_table(key, N, (B,)))``)."""
batched_turn = jax.jit(jax.vmap(turn))
"""(batch) -> (B,) int, the arm on turn in each game (-1: none)."""
batched_done = jax.jit(jax.vmap(done))
"""(batch) -> (B,) bool, the games whose task is done."""
batched_mask = jax.jit(jax.vmap(mask, in_axes=(None, 0, 0)))
"""(team, batch, (B,) arms) -> (B, N + 4) bool."""
batched_step = jax.jit(jax.vmap(step, in_axes=(None, 0, 0)))
"""(team, batch, (B,) actions) -> (batch, (B,) ticks, (B,) done)."""
