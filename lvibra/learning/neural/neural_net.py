"""The compact control agent's Q-networks (flax): one over the cells, and the paper's MLP.

:class:`CellQNet` scores every cell with parameters shared across cells, so one set of
parameters acts on any grid size. Each cell is described by its content and its durations seen
from where the arm is (the move there, the move from pack, its assemble and clean); an encoder
maps it to an embedding, and the mean embedding with a few table-wide counts is the context.

* the value of the state is a sum over the cells of a per-cell term (it grows with the pieces
  left, as the task time does, so it carries over to larger grids);
* moveTo(c) adds an advantage read from cell c's embedding and the context;
* assemble and clean add advantages read from the embedding of the cell the arm is over.

:class:`FlatMLP` is the paper's section 7 baseline: a multilayer perceptron over the whole state
(the content of every cell and the arm's location, one-hot), one output per action. It learns
one grid size and does not see durations.

Q-values are in units of :data:`REWARD_SCALE` seconds: a Q of -1 is 10 s of task time left.
"""

from __future__ import annotations

from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from lvibra.learning.modes import Architecture
from lvibra.learning.neural.dqn import mlp
from lvibra.learning.neural.jax_cell import (
    EMPTY,
    PIECE,
    PIECE_TRASH,
    TRASH,
    CellArrays,
    CellState,
    bound,
    here_of,
)

REWARD_SCALE = 10.0
"""Seconds per unit of Q (rewards are divided by it, so Q-values stay near 1 on a 6x6 task)."""
CELL_FEATURES = 10
GLOBAL_FEATURES = 7


def features(arrays: CellArrays, state: CellState) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """What the networks see of one state: (n_max, F) per-cell features, (G,) table-wide
    features, (n_max,) live cells (float), (n_max,) one-hot of the cell the arm is over."""
    k, n = state.size, arrays.n_max
    here = here_of(arrays, state.location)
    live = arrays.live[k].astype(jnp.float32)
    content = jax.nn.one_hot(state.cells, 4)
    is_here = (jnp.arange(n) == here).astype(jnp.float32)
    move_now = arrays.move[k, state.location] * (1.0 - is_here)
    move_pack = arrays.move[k, n + 1]
    cell_x = jnp.concatenate([
        content,
        jnp.stack([move_now, move_pack, arrays.assemble[k], arrays.clean[k], is_here, move_now - move_pack], axis=1),
    ], axis=1) * live[:, None]
    count = jnp.maximum(live.sum(), 1.0)
    where = jnp.stack([state.location == 0, here >= 0, state.location == n + 1]).astype(jnp.float32)
    share = jnp.stack([jnp.sum((state.cells == c) * live) for c in (PIECE, PIECE_TRASH, TRASH)]) / count
    glob = jnp.concatenate([where, share, (count / 36.0)[None]])
    return cell_x, glob, live, is_here


class CellQNet(nn.Module):
    """Q over the padded actions from :func:`features`, parameters shared across cells."""

    hidden: int = 64

    @nn.compact
    def __call__(self, cell_x: jax.Array, glob: jax.Array, live: jax.Array, here: jax.Array) -> jax.Array:
        h = self.hidden
        emb = nn.relu(mlp((h, h), cell_x, "encode"))  # (..., n, h)
        mean = (emb * live[..., None]).sum(-2) / jnp.maximum(live.sum(-1, keepdims=True), 1.0)
        context = nn.relu(mlp((h,), jnp.concatenate([mean, glob], -1), "context"))  # (..., h)
        joined = jnp.concatenate([emb, jnp.broadcast_to(context[..., None, :], emb.shape)], -1)
        # Each cell's share of the value reads the cell alone: what a piece costs does not
        # depend on the others (once the first is packed, every piece starts from pack), and a
        # share that ignored the context keeps the targets of the moves consistent.
        value = (mlp((h, 1), emb, "value")[..., 0] * live).sum(-1)  # (...,)
        # A linear path from a cell's own features: the optimal advantages of the moves are
        # linear in them (from pack every piece is alike; from elsewhere they differ by
        # move(here -> c) - move(pack -> c)), so the ranking that matters needs no fine fit.
        move = mlp((h, 1), joined, "move")[..., 0] + nn.Dense(1, name="move_linear")(cell_x)[..., 0]
        over = (emb * here[..., None]).sum(-2)  # the embedding of the cell the arm is over (0 off the grid)
        work = mlp((h, 2), jnp.concatenate([over, context], -1), "work")  # (..., 2)
        return value[..., None] + jnp.concatenate([move, work], -1)


class FlatMLP(nn.Module):
    """The paper's baseline: an MLP from the one-hot state to one Q per padded action."""

    n_max: int
    hidden: int = 256

    @nn.compact
    def __call__(self, cell_x: jax.Array, glob: jax.Array, live: jax.Array, here: jax.Array) -> jax.Array:
        content = cell_x[..., :4].reshape(*cell_x.shape[:-2], -1)
        x = jnp.concatenate([content, here, glob[..., :3]], -1)
        return mlp((self.hidden, self.hidden, self.n_max + 2), x, "mlp")


class AttentionQNet(nn.Module):
    """Q over the padded actions from :func:`features` by self-attention over the cells as
    tokens, with the arm as one more token (the attention model's encoder, Kool et al. 2019;
    POMO's, Kwon et al. 2020), pre-norm, over the live cells only. It reads what the arm
    stands on and the shares of P, PT and T, never the count of cells: every pooling is an
    attention-weighted mean, so a larger grid brings no input outside the range it learned on.
    The heads are :class:`CellQNet`'s: the value a sum of per-cell terms, a move's advantage
    read from its cell's token and the arm's (with the linear path), assemble and clean from
    the token of the cell the arm is over and the arm's."""

    hidden: int = 64
    heads: int = 4
    layers: int = 2

    @nn.compact
    def __call__(self, cell_x: jax.Array, glob: jax.Array, live: jax.Array, here: jax.Array) -> jax.Array:
        h = self.hidden
        cells = mlp((h, h), cell_x, "encode")  # (..., n, h)
        arm = mlp((h, h), glob[..., :6], "arm")[..., None, :]  # (..., 1, h): where it is, the shares
        x = jnp.concatenate([cells, arm], -2)
        seen = jnp.concatenate([live, jnp.ones_like(live[..., :1])], -1) > 0  # the arm's token is always live
        mask = nn.make_attention_mask(seen, seen)
        for i in range(self.layers):
            y = nn.LayerNorm(name=f"norm_a{i}")(x)
            x = x + nn.MultiHeadDotProductAttention(self.heads, name=f"attend{i}")(y, y, mask=mask)
            x = x + mlp((2 * h, h), nn.LayerNorm(name=f"norm_m{i}")(x), f"feed{i}")
        emb, context = x[..., :-1, :], x[..., -1, :]
        joined = jnp.concatenate([emb, jnp.broadcast_to(context[..., None, :], emb.shape)], -1)
        value = (mlp((h, 1), emb, "value")[..., 0] * live).sum(-1) + mlp((h, 1), context, "spare")[..., 0]
        move = mlp((h, 1), joined, "move")[..., 0] + nn.Dense(1, name="move_linear")(cell_x)[..., 0]
        over = (emb * here[..., None]).sum(-2)
        work = mlp((h, 2), jnp.concatenate([over, context], -1), "work")
        return value[..., None] + jnp.concatenate([move, work], -1)


def network(architecture: Architecture | str, n_max: int, hidden: int) -> nn.Module:
    """The flax module of an architecture over ``n_max`` padded cells."""
    architecture = Architecture(architecture)
    if architecture is Architecture.CELLS:
        return CellQNet(hidden)
    if architecture is Architecture.ATTENTION:
        return AttentionQNet(hidden)
    return FlatMLP(n_max, hidden)


def q_values(net: nn.Module, params: Any, arrays: CellArrays, state: CellState) -> jax.Array:
    """(A,) the Q-values of one state (vmap it for a batch), in units of REWARD_SCALE.

    The network learns what is left over after minus a lower bound of the time still needed
    (:func:`jax_cell.bound`), which is potential-based shaping (Ng, Harada and Russell 1999:
    the optimal policy is unchanged): the part to fit is a few seconds, not the whole task time,
    so the fine differences between moves are not lost in it."""
    q: jax.Array = net.apply(params, *features(arrays, state))  # type: ignore[assignment]
    return q - bound(arrays, state) / REWARD_SCALE




def empty_cells(n_max: int) -> jax.Array:
    """(n_max,) an all-empty table, for initialising a network's parameters."""
    return jnp.full((n_max,), EMPTY, jnp.int32)
