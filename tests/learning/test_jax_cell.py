"""The jitted one-arm environment against the MDP: the same next state and reward, step for step."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lvibra.cell.table import Content, TableState
from lvibra.learning.mdp import ActionTimes, step, time_mdp
from lvibra.learning.neural import jax_cell
from tests.conftest import model_for


@pytest.fixture(scope="module")
def grids():
    models = [model_for("panda", 2, 2), model_for("panda", 3, 3)]
    arrays = jax_cell.cell_arrays([m.layout for m in models], [ActionTimes.of(m) for m in models])
    return models, arrays


_step = jax.jit(jax.vmap(jax_cell.step, in_axes=(None, 0, 0)))
_valid = jax.jit(jax.vmap(jax_cell.valid_mask, in_axes=(None, 0)))


def _batch(arrays, size, locations, digits):
    n = arrays.n_max
    cells = np.zeros((len(locations), n), dtype=np.int32)
    cells[:, : digits.shape[1]] = digits
    return jax_cell.CellState(jnp.full(len(locations), size, jnp.int32), jnp.asarray(locations, jnp.int32),
                              jnp.asarray(cells))


def test_every_state_and_action_of_2x2_padded_to_3x3(grids):
    models, arrays = grids
    model = models[0]
    mdp, layout, n = time_mdp(model), model.layout, arrays.n_max
    locations = np.repeat(np.arange(mdp.n_locations), mdp.n_configs)
    digits = np.tile(mdp.digits, (mdp.n_locations, 1)).astype(np.int32)
    states = _batch(arrays, 0, [jax_cell.padded_location(layout, int(loc), n) for loc in locations], digits)
    valid = np.asarray(_valid(arrays, states))
    for a in range(layout.n_actions):
        pa = jax_cell.padded_action(layout, a, n)
        after, reward = _step(arrays, states, jnp.full(len(locations), pa, jnp.int32))
        nxt = mdp.next_state[:, a]
        want_loc, want_m = np.divmod(nxt, mdp.n_configs)
        want_loc = [jax_cell.padded_location(layout, int(loc), n) for loc in want_loc]
        np.testing.assert_array_equal(np.asarray(after.location), want_loc)
        np.testing.assert_array_equal(np.asarray(after.cells)[:, :4], mdp.digits[want_m])
        assert not np.asarray(after.cells)[:, 4:].any()
        np.testing.assert_array_equal(np.asarray(reward), mdp.reward[:, a].astype(np.float32))
        np.testing.assert_array_equal(valid[:, pa], mdp.valid[:, a])


@pytest.mark.slow
def test_random_rollouts_of_3x3_equal_the_scalar_step(grids):
    models, arrays = grids
    model = models[1]
    layout, n = model.layout, arrays.n_max
    rng = np.random.default_rng(3)
    invalid = np.float32(ActionTimes.of(model).invalid_cost_s)
    for _ in range(40):
        table = TableState(3, 3, tuple(Content(int(c)) for c in rng.integers(0, 4, 9)))
        location = layout.start_location
        state = _batch(arrays, 1, [location], np.array([[int(c) for c in table.cells]]))
        for _ in range(30):
            a = int(rng.integers(layout.n_actions))
            want = step(model, location, table, a)
            state, reward = _step(arrays, state, jnp.array([jax_cell.padded_action(layout, a, n)], jnp.int32))
            assert int(state.location[0]) == jax_cell.padded_location(layout, want.location, n)
            assert np.asarray(state.cells)[0].tolist() == [int(c) for c in want.table.cells]
            assert float(reward[0]) == (-np.float32(want.seconds) if want.valid else -invalid)
            assert bool(jax_cell.done(jax.tree.map(lambda x: x[0], state))) == want.table.done
            location, table = want.location, want.table


def test_offered_actions_are_the_useful_valid_ones(grids):
    _, arrays = grids
    cells = jnp.array([Content.PIECE, Content.TRASH, Content.EMPTY, Content.PIECE_TRASH] + [0] * 5, jnp.int32)
    at = lambda loc: jax_cell.offered_mask(arrays, jax_cell.CellState(jnp.int32(0), jnp.int32(loc), cells))
    n = arrays.n_max
    home = np.asarray(at(0))
    assert home[:4].tolist() == [True, True, False, True] and not home[4:].any()
    over_p = np.asarray(at(1))
    assert over_p[:4].tolist() == [False, True, False, True] and over_p[n] and not over_p[n + 1]
    over_t = np.asarray(at(2))
    assert not over_t[n] and over_t[n + 1]


@pytest.mark.slow
def test_random_tables_have_a_piece_and_only_live_cells(grids):
    _, arrays = grids
    keys = jax.random.split(jax.random.key(0), 400)
    states = jax.vmap(jax_cell.reset, in_axes=(0, None))(keys, arrays)
    cells, size = np.asarray(states.cells), np.asarray(states.size)
    assert set(size.tolist()) == {0, 1}
    assert np.all(np.isin(cells, [1, 3]).any(axis=1))
    assert not cells[size == 0][:, 4:].any()
    assert np.all(np.asarray(states.location) == 0)
