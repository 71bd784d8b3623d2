"""Admissible lower bounds on the makespan still to come in the game of the arms
(:mod:`lvibra.task.game`): the A* bounds of :func:`lvibra.learning.solvers.team_plan.exact`, one for
two arms (:class:`TeamBound`) and one for any number (:class:`WorkBound`).

It rests on the game's conflicts alone (two conflicting activities never run at once) and on
what every plan must still do (clean each PT, travel to and assemble each piece); the argument
is in :class:`TeamBound`'s docstring, the checks in ``tests/task/test_game.py``.
"""

from __future__ import annotations

import copy
import hashlib
from typing import NamedTuple

import numpy as np

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import Content
from lvibra.task.game import GameState, Team


class TeamBound:
    """An admissible lower bound [ticks] on the makespan still to come from a game state.

    **Weights.** Give each activity of arm 0 a weight ``f0`` and each of arm 1 a weight ``f1``,
    0 or 1, rests 0, such that ``f0[a] + f1[b] <= 1`` whenever ``a`` and ``b`` may run at the
    same time (they do not conflict). The game never runs two conflicting activities at once,
    so at every moment the two arms' current weights add up to at most 1: the time still to
    come is at least the weighted sum of the durations of whatever the arms do before the last
    piece is packed. For given work the best such weights are a minimum cut of the
    compatibility graph: ``f0`` is 1 on the activities ``X`` whose compatible partners all lie
    in a set ``U``, ``f1`` is 1 outside the partners of ``X``; :meth:`_family` enumerates them
    (``U`` a union of compatibility neighbourhoods) and keeps the maximal ones. Each arm's own
    busy time (its weight 1, the other's 0 but for exclusive activities) is one of them.

    **Work.** Whatever the plan, every PT left is cleaned once, by one arm, and every piece
    left is assembled once, by one arm, which travels to it first. An assemble ends at the
    pack station, so an arm's travel to its first piece starts where it stands (where its
    current activity ends) and to every later one at pack. Travel is a chain of moves (homeward
    ones included), at least the weighted shortest path ``D`` between its ends; a visit on the
    way (trash, a PT it only cleans, a cell it backs off from) costs at least nothing, by the
    triangle inequality of ``D``. An arm's current activity ends before the last piece is
    packed if the arm still assembles a piece, or if that activity is itself piece work (an
    assemble, the clean of a PT). So for each weight pair the time left is at least: each
    PT's cheaper weighted clean, plus, for the arms' split of the pieces (bitmask ``s``: arm 0
    assembles those), each arm's weighted assembles and travels from pack, the correction
    ``D(here, c) - D(pack, c)`` of its first piece, and the weighted rest of its current
    activity if it must end. The bound is the least over splits of the greatest over weight
    pairs: exact over the 2^p splits (p <= N pieces), which :meth:`_entry` tabulates once per
    table and pair of standing places.

    **One piece.** The time left is also at least, for every piece, the quickest way one arm
    can finish its current activity, get there, clean it (or wait for the other arm to clean
    it) and assemble it (:meth:`_chain`).

    All durations are whole ticks and the weights halves, so the sums are exact.
    ``tests/task/test_game.py`` checks the bound against the true time to go of every
    state reachable from every 2x2 table, and of 2x2 games with a seeded share of panda2's
    conflicts (where the weight pairs are dozens).
    """

    def __init__(self, team: Team) -> None:
        layout, acts = team.layout, team.activities
        n, L = layout.n_cells, layout.n_locations
        ticks = team.durations.astype(np.int64)
        moves = [(location, c) for location in range(L) for c in range(n) if layout.location_of(c) != location]
        assemble = np.array([acts.act(ActionKind.ASSEMBLE, c) for c in range(n)])
        clean = np.array([acts.act(ActionKind.CLEAN, c) for c in range(n)])
        possible = np.zeros(acts.n, dtype=bool)  # the activities the game can start (no failed assemble)
        possible[[acts.move(location, c) for location, c in moves]] = True
        possible[assemble] = possible[clean] = True
        f0, f1 = self._family(~team.conflict_table(0, 1) & possible[:, None] & possible[None, :], possible)
        weights = self._halves(np.stack([f0, f1], axis=1).astype(np.int64))  # (W, 2, A) in halves
        self.n_weights = len(weights)
        self.pack = pack = layout.pack_location
        dist = self._distances(team, weights * ticks[None])  # (W, 2, L, L)
        to_cells = dist[:, :, :, layout.cell_locations]  # (W, 2, L, N)
        # In halves of ticks, as int32 (a makespan of hours still fits).
        self.assemble = (weights[:, :, assemble] * ticks[None, :, assemble] + to_cells[:, :, pack, :]).astype(np.int32)
        self.first = (to_cells - to_cells[:, :, pack : pack + 1, :]).astype(np.int32)  # (W, 2, L, N)
        self.clean = (weights[:, :, clean] * ticks[None, :, clean]).min(axis=1).astype(np.int32)  # (W, N): cheaper arm
        self.current = [list(weights[:, k, :].T.astype(np.int32)) for k in range(2)]  # [k][activity] -> (W,)
        # The longest activity of each arm that may be running while it stands at a location
        # (where the activity ends): what its weighted rest adds at most.
        running = np.zeros((2, L), dtype=np.int64)
        for location, c in moves:
            end = layout.location_of(c)
            running[:, end] = np.maximum(running[:, end], ticks[:, acts.move(location, c)])
            running[:, layout.home_location] = np.maximum(running[:, layout.home_location],
                                                           ticks[:, acts.move(layout.home_location, c)])
        for kind in (ActionKind.CLEAN, ActionKind.ASSEMBLE_FAIL):
            for c in range(n):
                end = layout.location_of(c)
                running[:, end] = np.maximum(running[:, end], ticks[:, acts.act(kind, c)])
        running[:, pack] = ticks[:, assemble].max(axis=1)
        self.running = running.tolist()
        # Plain lists for the single-piece chains, computed in Python.
        plain = self._distances(team, ticks)[:, :, layout.cell_locations]
        self.reach = [plain[k].tolist() for k in range(2)]  # [k][location][cell], unweighted
        self.t_assemble = ticks[:, assemble].tolist()  # [k][cell]
        self.t_clean = ticks[:, clean].tolist()
        # The single-piece chain of each cell with nothing running, for a P and for a PT, by
        # where the arms stand: [here0][here1][cell] -> (P, PT).
        self.chains = [[[self._piece_chain(c, (h0, h1), (0, 0), 0) for c in range(n)] for h1 in range(L)]
                       for h0 in range(L)]
        self._entries: dict[tuple[tuple[int, ...], int, int], _Entry] = {}
        self._subsets_of: dict[tuple[tuple[int, ...], int, int], np.ndarray] = {}
        # Shared by every search on this team (they depend on the team alone): each arm's
        # _subsets over every set of cells from each place, and the row of each set of pieces.
        self._cell_sets: dict[tuple[int, int], np.ndarray] = {}
        self._rows_of: dict[tuple[int, ...], np.ndarray] = {}
        self._all_cells = tuple(range(n)) if n <= 10 else None  # 2^N rows per table at most

    def fresh(self) -> TeamBound:
        """This bound with empty per-search caches."""
        out = copy.copy(self)
        out._entries, out._subsets_of = {}, {}
        return out

    @staticmethod
    def _halves(pairs: np.ndarray) -> np.ndarray:
        """(W', 2, A) weights in halves: every pair of ``pairs`` (W, 2, A) doubled, and each
        averaged with either arm's busy time (the pairs with the most 1s for arm 0, for arm 1).
        An average of valid weights is valid. The least over who cleans each PT and which way
        an arm travels is taken for each weight pair on its own, which lets two pairs disagree
        about it; their average has to agree (on panda2 3x3 this lifts the bound at the start
        of the densest tables from about 0.83 to 0.89 of the optimum)."""
        extremes = sorted({int(pairs[:, 0].sum(axis=1).argmax()), int(pairs[:, 1].sum(axis=1).argmax())})
        mixed = [pairs[[i for i in range(len(pairs)) if i != e]] + pairs[e] for e in extremes]
        return np.unique(np.concatenate([2 * pairs, *mixed]), axis=0)

    @staticmethod
    def _family(compatible: np.ndarray, possible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every maximal weight pair (f0, f1) of 0s and 1s (see the class docstring), (W, A)
        each, from ``compatible[a, b]``: activity a of arm 0 and b of arm 1 may run together."""
        partners = [frozenset(np.flatnonzero(row)) for row in compatible]
        neighbourhoods = sorted({p for p in partners if p}, key=sorted)
        if len(neighbourhoods) <= 14:
            unions = [frozenset().union(*(u for i, u in enumerate(neighbourhoods) if bits >> i & 1))
                      for bits in range(1 << len(neighbourhoods))]
        else:  # too many to take every union: each alone, none and all (still valid weights)
            unions = [frozenset(), *neighbourhoods, frozenset().union(*neighbourhoods)]
        pairs: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        for union in unions:
            x = possible & np.array([p <= union for p in partners])
            pair = (x, possible & ~compatible[x].any(axis=0))
            pairs[np.concatenate(pair).tobytes()] = pair
        found = list(pairs.values())
        keep = [p for p in found if not any((q[0] >= p[0]).all() and (q[1] >= p[1]).all()
                                            and ((q[0] > p[0]).any() or (q[1] > p[1]).any()) for q in found)]
        return np.array([p[0] for p in keep]), np.array([p[1] for p in keep])

    @staticmethod
    def _distances(team: Team, cost: np.ndarray) -> np.ndarray:
        """(..., L, L) the least travel between locations when activity ``a`` costs ``cost[...,
        a]`` (any leading shape): moves to cells, and home from a cell (the reverse of home ->
        cell, the same activity)."""
        layout, acts = team.layout, team.activities
        L, home = layout.n_locations, layout.home_location
        edges = [(location, layout.location_of(c), acts.move(location, c))
                 for location in range(L) for c in range(layout.n_cells) if layout.location_of(c) != location]
        edges += [(layout.location_of(c), home, acts.move(home, c)) for c in range(layout.n_cells)]
        d = np.full((*cost.shape[:-1], L, L), np.iinfo(np.int64).max // 4, dtype=np.int64)
        for start, end, activity in edges:  # at most one edge per pair: home -> c and c -> home differ
            d[..., start, end] = cost[..., activity]
        d[..., np.arange(L), np.arange(L)] = 0
        for m in range(L):  # Floyd-Warshall
            d = np.minimum(d, d[..., :, m : m + 1] + d[..., m : m + 1, :])
        return d

    def _subsets(self, pieces: tuple[int, ...], k: int, here: int) -> np.ndarray:
        """(2^p, W): for every set of ``pieces`` (bit i: pieces[i]) that arm ``k`` assembles,
        starting at ``here``, its weighted assembles, travels from pack and first correction."""
        cells = self._all_cells
        if cells is not None and pieces != cells:  # the rows of the table over every cell
            every = self._cell_sets.get((k, here))
            if every is None:
                every = self._cell_sets[k, here] = self._subsets(cells, k, here)
            rows = self._rows_of.get(pieces)
            if rows is None:
                rows = np.zeros(1, dtype=np.intp)
                for c in pieces:
                    rows = np.concatenate([rows, rows | (1 << c)])
                self._rows_of[pieces] = rows
            return every[rows]  # type: ignore[no-any-return]
        key = (pieces, k, here)
        known = self._subsets_of.get(key)
        if known is not None:
            return known
        total = np.zeros((1 << len(pieces), self.n_weights), dtype=np.int32)  # halves of ticks fit
        least = np.full_like(total, np.iinfo(np.int32).max // 4)  # the first correction; none for no piece
        for i, c in enumerate(pieces):
            half = 1 << i
            total[half : 2 * half] = total[:half] + self.assemble[:, k, c]
            least[half : 2 * half] = np.minimum(least[:half], self.first[:, k, here, c])
        least[0] = 0
        out = total + least
        self._subsets_of[key] = out
        return out

    def _entry(self, key: tuple[tuple[int, ...], int, int]) -> _Entry:
        table, here0, here1 = key
        plain = table
        if Content.TRASH in table:  # trash and empty cells weigh alike
            plain = tuple(Content.EMPTY if v == Content.TRASH else v for v in table)
            entry = self._entries.get((plain, here0, here1))
            if entry is not None:
                self._entries[key] = entry
                return entry
        pieces = tuple(c for c, v in enumerate(table) if v == Content.PIECE or v == Content.PIECE_TRASH)
        dirty = [c for c in pieces if table[c] == Content.PIECE_TRASH]
        work = self._subsets(pieces, 0, here0) + self._subsets(pieces, 1, here1)[::-1]
        if dirty:
            work += self.clean[:, dirty].sum(axis=1, dtype=np.int32)
        worst = work.max(axis=1)
        least = int(worst.min())  # halves
        # One arm at most is busy when the bound is asked (the other decides), and its rest
        # adds at most `running` to any weight: a split already that far above the least
        # never gives the minimum. Row 0 leaves arm 0 idle, the last row arm 1.
        keep = worst < least + 2 * max(self.running[0][here0], self.running[1][here1])
        keep[0] = keep[-1] = True
        rows = np.flatnonzero(keep)
        chains = self.chains[here0][here1]
        chain = max((chains[c][table[c] == Content.PIECE_TRASH] for c in pieces), default=0)
        entry = _Entry(work[rows], (int(worst[0]), int(worst[-1])), -(-least // 2), chain)
        self._entries[key] = self._entries[plain, here0, here1] = entry
        return entry

    def _piece_chain(self, c: int, here: tuple[int, int], left: tuple[int, int], ready: int) -> tuple[int, int]:
        """The quickest single-arm chain for a P and for a PT at cell ``c`` [ticks]: finish the
        current activity (``left``), get there, clean it or wait for the other arm to (or for
        a clean under way, ``ready``), assemble."""
        reach, t_assemble, t_clean = self.reach, self.t_assemble, self.t_clean
        arrive0 = left[0] + reach[0][here[0]][c]
        arrive1 = left[1] + reach[1][here[1]][c]
        piece = min(max(arrive0, ready) + t_assemble[0][c], max(arrive1, ready) + t_assemble[1][c])
        cleaned0, cleaned1 = arrive0 + t_clean[0][c], arrive1 + t_clean[1][c]
        dirty = min(min(cleaned0, max(arrive0, cleaned1)) + t_assemble[0][c],
                    min(cleaned1, max(arrive1, cleaned0)) + t_assemble[1][c])
        return piece, dirty

    def _chain(self, table: tuple[int, ...], here: tuple[int, int], left: tuple[int, int],
               ready: tuple[int, int] | None) -> int:
        """The longest single-piece chain over the pieces of ``table``; ``ready`` is (cell,
        ticks left) of a piece being cleaned."""
        lead = 0
        for c, v in enumerate(table):
            if v == Content.PIECE or v == Content.PIECE_TRASH:
                wait = ready[1] if ready is not None and ready[0] == c else 0
                lead = max(lead, self._piece_chain(c, here, left, wait)[v == Content.PIECE_TRASH])
        return lead

    def __call__(self, state: GameState) -> int:
        first, second = state.arms
        table = state.table
        lead = 0
        ready = None
        committed = [False, False]  # the arm's current activity is piece work
        for k, arm in enumerate(state.arms):
            if arm.left > 0 and arm.cell >= 0:
                v = table[arm.cell]
                if v == Content.PIECE and arm.content == Content.EMPTY:  # being assembled: its rest is
                    table = (*table[: arm.cell], Content.EMPTY, *table[arm.cell + 1 :])  # the arm's activity
                    lead = max(lead, arm.left)
                    committed[k] = True
                elif v == Content.PIECE_TRASH and arm.content == Content.PIECE:  # being cleaned: a P after
                    table = (*table[: arm.cell], Content.PIECE, *table[arm.cell + 1 :])
                    ready = (arm.cell, arm.left)
                    committed[k] = True
        key = (table, first.location, second.location)
        entry = self._entries.get(key)
        if entry is None:
            entry = self._entry(key)
        if not first.left and not second.left:
            return max(lead, entry.chain, entry.least)
        if first.left and second.left:  # not a decision state: no split may be left out
            return max(lead, self._both_busy(state, key, committed), entry.chain)
        k, arm = (0, first) if first.left else (1, second)
        values = (entry.work + self.current[k][arm.activity] * arm.left).max(axis=1)
        if not committed[k]:  # where arm k assembles nothing its activity may outlast the task
            values[0 if k == 0 else -1] = entry.idle[k]
        value = -(-int(values.min()) // 2)  # halves -> ticks, rounded up
        chain = entry.chain
        if chain + arm.left > value:
            left = (arm.left, 0) if k == 0 else (0, arm.left)
            chain = self._chain(table, (first.location, second.location), left, ready)
        return max(lead, chain, value)

    def _both_busy(self, state: GameState, key: tuple[tuple[int, ...], int, int], committed: list[bool]) -> int:
        table, here0, here1 = key
        pieces = tuple(c for c, v in enumerate(table) if v == Content.PIECE or v == Content.PIECE_TRASH)
        dirty = [c for c in pieces if table[c] == Content.PIECE_TRASH]
        work = self._subsets(pieces, 0, here0) + self._subsets(pieces, 1, here1)[::-1] + self.clean[:, dirty].sum(axis=1)
        splits = np.arange(len(work))
        for k, arm in enumerate(state.arms):
            must = (splits != 0 if k == 0 else splits != len(work) - 1) | committed[k]
            work = work + must[:, None] * (self.current[k][arm.activity] * arm.left)
        return -(-int(work.max(axis=1).min()) // 2)


class WorkBound:
    """An admissible lower bound [ticks] on the makespan still to come, for any number of arms.

    **One piece.** Every piece left is assembled by one arm after it finishes its current
    activity and travels to the piece's cell (at least the shortest chain of its moves,
    ``reach``); a PT is cleaned first, by any arm, after that arm's own finish and travel. So
    the time left is at least, for each piece, the least over arms of finish + travel +
    assemble, and for a PT the least finish + travel + clean over arms plus the least
    assemble. A piece whose cell an activity is changing now is finished (an assemble: its
    end) or needs only its assemble after that activity (the clean of a PT).

    **All the work.** The N arms together are busy at least the sum, over the pieces left, of
    the least assemble, the least clean of each PT and, for every piece's cell where no arm
    stands, the least move into it; they are N, so the time left is at least that sum over N.

    All durations are whole ticks, so the sums are exact; ``tests/task/test_bound.py`` checks the
    bound against the true time to go of every reachable state of seeded games.
    """

    def __init__(self, team: Team) -> None:
        layout, acts = team.layout, team.activities
        n = layout.n_cells
        ticks = team.durations.astype(np.int64)
        self.n_arms = team.n_arms
        assemble = [acts.act(ActionKind.ASSEMBLE, c) for c in range(n)]
        clean = [acts.act(ActionKind.CLEAN, c) for c in range(n)]
        reach = TeamBound._distances(team, ticks)[:, :, layout.cell_locations]  # (arms, L, N)
        self.reach = reach.tolist()
        self.t_assemble = ticks[:, assemble].tolist()  # [k][cell]
        self.t_clean = ticks[:, clean].tolist()
        self.least_assemble = ticks[:, assemble].min(axis=0).tolist()
        self.least_clean = ticks[:, clean].min(axis=0).tolist()
        into = np.full(n, np.iinfo(np.int64).max // 4, dtype=np.int64)
        for location in range(layout.n_locations):
            for c in range(n):
                if layout.location_of(c) != location:
                    into[c] = min(into[c], int(ticks[:, acts.move(location, c)].min()))
        self.least_into = into.tolist()
        self.cell_locations = layout.cell_locations.tolist()

    def fresh(self) -> WorkBound:
        """This bound (it keeps no per-search state)."""
        return self

    def __call__(self, state: GameState) -> int:
        table, arms = state.table, state.arms
        changing = {a.cell: a for a in arms if a.left > 0 and a.cell >= 0}
        standing = {a.location for a in arms}
        longest = work = 0
        for c, v in enumerate(table):
            if v != Content.PIECE and v != Content.PIECE_TRASH:
                continue
            busy = changing.get(c)
            if busy is not None:
                if busy.content != Content.PIECE:  # being assembled: done at its end
                    longest = max(longest, busy.left)
                    continue
                chain = busy.left + self.least_assemble[c]  # being cleaned: assembled after
                work += self.least_assemble[c]
            else:
                if v == Content.PIECE:
                    chain = min(a.left + self.reach[k][a.location][c] + self.t_assemble[k][c]
                                for k, a in enumerate(arms))
                else:
                    chain = min(a.left + self.reach[k][a.location][c] + self.t_clean[k][c]
                                for k, a in enumerate(arms)) + self.least_assemble[c]
                    work += self.least_clean[c]
                work += self.least_assemble[c]
                if self.cell_locations[c] not in standing:
                    work += self.least_into[c]
            longest = max(longest, chain)
        return max(longest, -(-work // self.n_arms))


class _Entry(NamedTuple):
    """What :class:`TeamBound` tabulates for one table and the arms' two standing places."""

    work: np.ndarray
    """(rows, W) the weighted work of the splits that may still give the least; the first row
    leaves arm 0 idle (arm 1 assembles every piece), the last row arm 1."""
    idle: tuple[int, int]
    """The greatest weighted work of the split leaving arm 0, arm 1 idle."""
    least: int
    """The bound with no activity running (the least over every split)."""
    chain: int
    """The longest single-piece chain with no activity running."""


_BOUNDS: dict[bytes, TeamBound | WorkBound] = {}
"""The bound's tables by what they depend on (the grid, the durations, the conflicts), so a team
built again (each CLI call builds one) does not compute them again; a few at most."""


def bound_for(team: Team) -> TeamBound | WorkBound:
    """A fresh bound for one search (empty caches), its tables computed once per game: the
    weight-pair bound (:class:`TeamBound`, whose argument is made for a pair of arms) for two
    arms, the work bound (:class:`WorkBound`) for any other number."""
    layout = team.layout
    key = hashlib.sha256(b"%d %d " % (layout.rows, layout.cols) + team.durations.tobytes()
                         + b"".join(np.packbits(t).tobytes() for t in team.tables.pairs)).digest()
    known = _BOUNDS.get(key)
    if known is None:
        if len(_BOUNDS) >= 8:
            _BOUNDS.pop(next(iter(_BOUNDS)))
        known = _BOUNDS[key] = TeamBound(team) if team.n_arms == 2 else WorkBound(team)
    return known.fresh()
