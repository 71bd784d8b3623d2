"""The central learner's Q-network (flax) for a cell of any number of arms: one network over the
cells that acts for whichever arm is on turn, with parameters shared across cells.

The network sees the game from the **arm on turn** ("mine") and **each other arm**, in turn
order after it (with two arms: the other one): every cell is described by its content (now,
and once the other arms' current activities have had their effect), each arm's durations
there (its move there from where it is or where its current activity ends, for another arm
also counting the time its activity still runs; its move there from pack, its assemble and
clean), which arm holds it, whether the arm on turn is over it, whether the mask lets the arm
on turn move there, and whether working it would conflict with another arm as it stands (and
each other's work with this arm where it stands). Table-wide features say which arm is on
turn, where each stands (home, a cell, pack), what each other arm does and for how long yet
[s], whether it waits, and which of assemble, clean, home and wait the mask allows. The widths
grow with the arms (:func:`cell_features`, :func:`global_features`).

The head follows :class:`~lvibra.learning.neural.neural_net.CellQNet`: a shared encoder embeds every
cell; one round of messages adds to each embedding what it reads from the mean and the max of
all of them (the makespan is a max over the arms, not a sum); the value of the state is a
sum of per-cell terms plus a term of the context; a move to cell c adds an advantage read from
c's embedding, and assemble, clean, home and wait add advantages read from the embedding of
the cell the arm is over (zero off the grid) and the context. Nothing depends on the number of
cells but through sums, means and maxima, so the parameters could act on another grid of the
same cell.

Q-values are in units of :data:`~lvibra.learning.neural.neural_net.REWARD_SCALE` seconds.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import N_CONTENTS, Content
from lvibra.learning.neural.dqn import mlp
from lvibra.learning.neural.team_jax import JaxState, JaxTeam
from lvibra.task.game import Team

_REST, _MOVE, _ASSEMBLE, _FAIL, _CLEAN = range(5)
"""Activity kinds, each other arm's current one is shown one-hot."""


def cell_features(n_arms: int) -> int:
    """The features of a cell (26 with two arms: 9 more per other arm)."""
    return 17 + 9 * (n_arms - 1)


def global_features(n_arms: int) -> int:
    """The table-wide features (23 with two arms: 11 more per other arm, one per arm on turn)."""
    return 11 + n_arms + 10 * (n_arms - 1)


class TeamArrays(NamedTuple):
    """What the features read of a team beyond :class:`JaxTeam` (a pytree of fixed arrays)."""

    move: jax.Array
    """(K, L, N) float: each arm's move from each location to each cell [s] (0 to the cell it is over)."""
    assemble: jax.Array
    """(K, N) float: each arm's assemble at each cell [s]."""
    clean: jax.Array
    """(K, N) float: each arm's clean at each cell [s]."""
    conflicts: jax.Array
    """(K, K, A, A) bool: ``conflicts[k, j, mine, theirs]``, arm k's activity ``mine``
    conflicts with arm j's ``theirs`` (the pair's conflict table from arm k's side)."""
    assemble_act: jax.Array
    """(N,) int: the activity of assembling at each cell (both arms share the encoding)."""
    clean_act: jax.Array
    """(N,) int: the activity of cleaning at each cell."""
    kind: jax.Array
    """(A,) int: each activity's kind (rest, move, assemble, failed assemble, clean)."""
    pack: jax.Array
    """() int: the pack location."""
    period: jax.Array
    """() float: one tick [s]."""
    limit: jax.Array
    """() int: the most decisions of a play (Team.decision_limit)."""

    @classmethod
    def of(cls, team: Team) -> TeamArrays:
        """The arrays of ``team`` (its durations and conflict table; its Activities encoding)."""
        layout, acts = team.layout, team.activities
        L, N = layout.n_locations, layout.n_cells
        seconds = team.durations * team.period
        moves = np.array([[acts.move(loc, c) for c in range(N)] for loc in range(L)])
        assemble = np.array([acts.act(ActionKind.ASSEMBLE, c) for c in range(N)])
        fail = np.array([acts.act(ActionKind.ASSEMBLE_FAIL, c) for c in range(N)])
        clean = np.array([acts.act(ActionKind.CLEAN, c) for c in range(N)])
        kind = np.full(acts.n, _MOVE)
        kind[[acts.rest(loc) for loc in range(L)]] = _REST
        kind[assemble], kind[fail], kind[clean] = _ASSEMBLE, _FAIL, _CLEAN
        arms = range(team.n_arms)
        pairs = np.stack([np.stack([np.zeros((acts.n, acts.n), dtype=bool) if j == k else
                                    np.asarray(team.conflict_table(k, j), dtype=bool) for j in arms]) for k in arms])
        f = jnp.float32
        return cls(move=jnp.asarray(seconds[:, moves], f), assemble=jnp.asarray(seconds[:, assemble], f),
                   clean=jnp.asarray(seconds[:, clean], f), conflicts=jnp.asarray(pairs),
                   assemble_act=jnp.asarray(assemble, jnp.int32), clean_act=jnp.asarray(clean, jnp.int32),
                   kind=jnp.asarray(kind, jnp.int32), pack=jnp.asarray(layout.pack_location, jnp.int32),
                   period=jnp.asarray(team.period, f), limit=jnp.asarray(team.decision_limit(), jnp.int32))


def _where_kind(jt: JaxTeam, ta: TeamArrays, location: jax.Array) -> jax.Array:
    """(3,) one-hot: home, over a cell, pack."""
    return jnp.stack([location == jt.home, jt.cells[location] >= 0, location == ta.pack]).astype(jnp.float32)


def features(jt: JaxTeam, ta: TeamArrays, state: JaxState, k: jax.Array,
             mask: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """What the network sees of one decision state, arm ``k`` on turn with ``mask`` ((N + 4,)
    bool): (N, :func:`cell_features`) per-cell features, (:func:`global_features`,) table-wide
    features, (N,) one-hot of the cell arm ``k`` is over (all zero off the grid)."""
    n, n_arms = state.table.shape[0], state.left.shape[0]
    others = [(k + 1 + i) % n_arms for i in range(n_arms - 1)]  # in turn order after k
    cells = jnp.arange(n)
    mine = state.location[k]
    here = jt.cells[mine]
    is_here = (cells == here).astype(jnp.float32)
    f32 = jnp.float32
    my_rest = jt.rests[mine]

    def clash(work: jax.Array) -> jax.Array:
        # Would my work at each cell clash with another arm's activity or with it standing
        # where that ends: who may work where.
        out = jnp.zeros(work.shape, bool)
        for j in others:
            mine_vs = ta.conflicts[k, j]
            out = out | mine_vs[work, state.activity[j]] | mine_vs[work, jt.rests[state.location[j]]]
        return out.astype(f32)

    my_move = ta.move[k, mine]
    # The table once the other arms' current activities have had their effect (each shows at its end).
    pending = state.table
    for j in others:
        pending = jnp.where(cells == state.cell[j], state.content[j], pending)
    theirs = []  # each other arm's durations at every cell
    held = []  # the cells each other arm holds
    their_work = []  # would each other arm's work clash with me standing here
    for j in others:
        at = state.location[j]
        their_move = ta.move[j, at]
        theirs += [their_move, their_move + state.left[j] * ta.period, ta.move[j, ta.pack], ta.assemble[j],
                   ta.clean[j]]
        held += [(cells == jt.cells[at]).astype(f32), (cells == jt.cells[state.origin[j]]).astype(f32)]
        their_work += [ta.conflicts[j, k][ta.assemble_act, my_rest].astype(f32),
                       ta.conflicts[j, k][ta.clean_act, my_rest].astype(f32)]
    cell_x = jnp.concatenate([
        jax.nn.one_hot(state.table, N_CONTENTS), jax.nn.one_hot(pending, N_CONTENTS),
        jnp.stack([
            my_move, ta.move[k, ta.pack], ta.assemble[k], ta.clean[k], my_move - ta.move[k, ta.pack],
            *theirs, is_here, *held, mask[:n].astype(f32), clash(ta.assemble_act), clash(ta.clean_act), *their_work,
        ], axis=1),
    ], axis=1)
    share = jnp.stack([jnp.mean(state.table == int(c)) for c in (Content.PIECE, Content.PIECE_TRASH, Content.TRASH)])
    glob = jnp.concatenate([
        jax.nn.one_hot(k, n_arms), _where_kind(jt, ta, mine), *(_where_kind(jt, ta, state.location[j]) for j in others),
        jnp.stack([state.left[j] * ta.period for j in others]), jnp.stack([state.waiting[j] for j in others]).astype(f32),
        *(jax.nn.one_hot(ta.kind[state.activity[j]], 5) for j in others), mask[n:].astype(f32), share.astype(f32),
        jnp.full(1, n / 36.0, f32),
    ])
    return cell_x, glob, is_here


class TeamQNet(nn.Module):
    """Q over the arm on turn's N + 4 actions from :func:`features`, parameters shared across
    cells (see the module docstring)."""

    hidden: int = 64

    @nn.compact
    def __call__(self, cell_x: jax.Array, glob: jax.Array, here: jax.Array) -> jax.Array:
        h = self.hidden
        emb = nn.relu(mlp((h, h), cell_x, "encode"))  # (..., n, h)
        # One round of messages: each cell sees the mean and the max of all cells (what the
        # other cells offer either arm), as the makespan is a max over the arms, not a sum.
        pooled = jnp.concatenate([emb.mean(-2), emb.max(-2)], -1)
        emb = nn.relu(mlp((h,), jnp.concatenate([emb, jnp.broadcast_to(pooled[..., None, :], emb.shape[:-1] + (2 * h,))],
                                                 -1), "mix")) + emb
        pooled = jnp.concatenate([emb.mean(-2), emb.max(-2), glob], -1)
        context = nn.relu(mlp((h,), pooled, "context"))  # (..., h)
        joined = jnp.concatenate([emb, jnp.broadcast_to(context[..., None, :], emb.shape)], -1)
        value = mlp((h, 1), joined, "value")[..., 0].sum(-1) + mlp((h, 1), context, "spare")[..., 0]
        move = mlp((h, 1), joined, "move")[..., 0]  # (..., n)
        over = (emb * here[..., None]).sum(-2)
        stay = mlp((h, 4), jnp.concatenate([over, context], -1), "stay")  # assemble, clean, home, wait
        return value[..., None] + jnp.concatenate([move, stay], -1)


def q_values(net: nn.Module, params: Any, cell_x: jax.Array, glob: jax.Array, here: jax.Array) -> jax.Array:
    """(..., N + 4) the Q-values of :func:`features` (any leading batch axes)."""
    return net.apply(params, cell_x, glob, here)  # type: ignore[return-value]
