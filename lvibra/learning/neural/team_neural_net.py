"""The central two-arm learner's Q-network (flax): one network over the cells that acts for
whichever arm is on turn, with parameters shared across cells.

The network sees the game from the **arm on turn** ("mine") and the **other arm**: every cell
is described by its content (now, and once the other arm's current activity has had its
effect), each arm's durations there (its move there from where it is or where its current
activity ends, for the other arm also counting the time its activity still runs; its move
there from pack, its assemble and clean), which arm holds it, whether the arm on turn is over
it, whether the mask lets the arm on turn move there, and whether working it would conflict
with the other arm as it stands (and the other's work with this arm where it stands).
Table-wide features say which arm is on turn, where each stands (home, a cell, pack), what
the other arm does and for how long yet [s], whether it waits, and which of assemble, clean,
home and wait the mask allows.

The head follows :class:`~lvibra.learning.neural.neural_net.CellQNet`: a shared encoder embeds every
cell; one round of messages adds to each embedding what it reads from the mean and the max of
all of them (the makespan is a max over the two arms, not a sum); the value of the state is a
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

CELL_FEATURES = 26
GLOBAL_FEATURES = 23
_REST, _MOVE, _ASSEMBLE, _FAIL, _CLEAN = range(5)
"""Activity kinds, the other arm's current one is shown one-hot."""


class TeamArrays(NamedTuple):
    """What the features read of a team beyond :class:`JaxTeam` (a pytree of fixed arrays)."""

    move: jax.Array
    """(2, L, N) float: each arm's move from each location to each cell [s] (0 to the cell it is over)."""
    assemble: jax.Array
    """(2, N) float: each arm's assemble at each cell [s]."""
    clean: jax.Array
    """(2, N) float: each arm's clean at each cell [s]."""
    conflicts: jax.Array
    """(2, A, A) bool: ``conflicts[k, mine, theirs]``, arm k's activity ``mine`` conflicts with
    the other arm's ``theirs`` (the conflict table, transposed for arm 1)."""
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
        table = np.asarray(team.conflict_table(0, 1), dtype=bool)
        f = jnp.float32
        return cls(move=jnp.asarray(seconds[:, moves], f), assemble=jnp.asarray(seconds[:, assemble], f),
                   clean=jnp.asarray(seconds[:, clean], f), conflicts=jnp.asarray(np.stack([table, table.T])),
                   assemble_act=jnp.asarray(assemble, jnp.int32), clean_act=jnp.asarray(clean, jnp.int32),
                   kind=jnp.asarray(kind, jnp.int32), pack=jnp.asarray(layout.pack_location, jnp.int32),
                   period=jnp.asarray(team.period, f), limit=jnp.asarray(team.decision_limit(), jnp.int32))


def _where_kind(jt: JaxTeam, ta: TeamArrays, location: jax.Array) -> jax.Array:
    """(3,) one-hot: home, over a cell, pack."""
    return jnp.stack([location == jt.home, jt.cells[location] >= 0, location == ta.pack]).astype(jnp.float32)


def features(jt: JaxTeam, ta: TeamArrays, state: JaxState, k: jax.Array,
             mask: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """What the network sees of one decision state, arm ``k`` on turn with ``mask`` ((N + 4,)
    bool): (N, CELL_FEATURES) per-cell features, (GLOBAL_FEATURES,) table-wide features, (N,)
    one-hot of the cell arm ``k`` is over (all zero off the grid)."""
    n = state.table.shape[0]
    other = 1 - k
    cells = jnp.arange(n)
    mine, theirs = state.location[k], state.location[other]
    here = jt.cells[mine]
    is_here = (cells == here).astype(jnp.float32)
    f32 = jnp.float32
    # Would my work at each cell clash with the other arm's activity or with it standing where
    # that ends, and would its work there clash with me standing here: who may work where.
    their_act, their_rest, my_rest = state.activity[other], jt.rests[theirs], jt.rests[mine]
    mine_vs = ta.conflicts[k]
    theirs_vs = ta.conflicts[other]

    def clash(work: jax.Array) -> jax.Array:
        return (mine_vs[work, their_act] | mine_vs[work, their_rest]).astype(f32)

    my_move, their_move = ta.move[k, mine], ta.move[other, theirs]
    # The table once the other arm's current activity has had its effect (it shows at its end).
    pending = jnp.where(cells == state.cell[other], state.content[other], state.table)
    cell_x = jnp.concatenate([
        jax.nn.one_hot(state.table, N_CONTENTS), jax.nn.one_hot(pending, N_CONTENTS),
        jnp.stack([
            my_move, ta.move[k, ta.pack], ta.assemble[k], ta.clean[k], my_move - ta.move[k, ta.pack],
            their_move, their_move + state.left[other] * ta.period, ta.move[other, ta.pack], ta.assemble[other],
            ta.clean[other],
            is_here, (cells == jt.cells[theirs]).astype(f32), (cells == jt.cells[state.origin[other]]).astype(f32),
            mask[:n].astype(f32), clash(ta.assemble_act), clash(ta.clean_act),
            theirs_vs[ta.assemble_act, my_rest].astype(f32), theirs_vs[ta.clean_act, my_rest].astype(f32),
        ], axis=1),
    ], axis=1)
    share = jnp.stack([jnp.mean(state.table == int(c)) for c in (Content.PIECE, Content.PIECE_TRASH, Content.TRASH)])
    glob = jnp.concatenate([
        jax.nn.one_hot(k, 2), _where_kind(jt, ta, mine), _where_kind(jt, ta, theirs),
        (state.left[other] * ta.period)[None], state.waiting[other][None].astype(f32),
        jax.nn.one_hot(ta.kind[their_act], 5), mask[n:].astype(f32), share.astype(f32), jnp.full(1, n / 36.0, f32),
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
