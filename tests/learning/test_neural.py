"""The compact learner: a short run learns 2x2, its file round-trips, is checked against the
cell, is the same bytes for the same seed, and an interrupted run resumes to those bytes."""

from __future__ import annotations

import dataclasses
import itertools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import Content, TableState
from lvibra.errors import PolicyFileError, TrainingInterrupted
from lvibra.learning.mdp import ActionTimes
from lvibra.learning.modes import Solver
from lvibra.learning.neural import jax_cell
from lvibra.learning.neural.dqn import NeuralConfig
from lvibra.learning.neural.neural_dqn import make_evaluate
from lvibra.learning.neural.neural_policy import load_neural_policy
from lvibra.learning.neural.neural_train import neural_target, parse_sizes, train_neural
from lvibra.learning.plan import run_controller
from lvibra.learning.solve import plan_table
from lvibra.learning.solvers.closed_form import Distances, closed_form_plan, optimal_time
from tests.conftest import interrupt_at, model_for

pytestmark = pytest.mark.slow  # a 300 000-step training run (the learning claim) and three short ones

CONFIG = NeuralConfig(steps=300_000, updates=4, batch=64, learning_rate=2e-3, chunk=50, seed=0)
"""Measured: optimal on all 240 tables of 2x2 with seeds 0, 2 and 3, on 239 with seed 4 and 237
with seed 1 (at most 1.5 % over on the others), in a third of the time of batch 256 (the run
this test trained before: 240, 239 and 240 with seeds 0 to 2). The updates are 90 % of a run's
time and scale with the batch; batch 32 is too few (228 with seed 2)."""
SHORT = dataclasses.replace(CONFIG, steps=25_600, seed=1)
"""Two chunks, short enough to train three times (for bytes and resume); only its length and
seed differ from CONFIG's, so it runs CONFIG's compiled program."""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    spec = load_cell("panda")
    target = neural_target(spec, [(2, 2)], lambda s: model_for("panda", s.grid.rows, s.grid.cols))
    path = tmp_path_factory.mktemp("neural") / "policy.npz"
    return spec, target, path, train_neural(target, CONFIG, path)


def _every_table(n_cells: int) -> np.ndarray:
    cells = np.array(list(itertools.product(range(4), repeat=n_cells)))
    return cells[np.isin(cells, [Content.PIECE, Content.PIECE_TRASH]).any(axis=1)]


def test_a_short_run_learns_every_2x2_table(trained):
    _, target, _, policy = trained
    model, arrays = target.models[0], target.arrays()
    cells = _every_table(4)
    times = ActionTimes.of(model)
    optimum = optimal_time(times, Distances.of(model.layout, times), np.zeros(len(cells), int), cells)
    states = jax_cell.CellState(jnp.zeros(len(cells), jnp.int32), jnp.zeros(len(cells), jnp.int32),
                                jnp.asarray(cells, jnp.int32))
    seconds, finished = make_evaluate(CONFIG, arrays.n_max)(jax.tree.map(jnp.asarray, policy.params), states, arrays)
    ratio = np.asarray(seconds, dtype=np.float64) / optimum
    assert np.all(np.asarray(finished))
    np.testing.assert_allclose(ratio, 1.0, rtol=0, atol=1e-5)  # the optimum on every table, within float32


def test_the_file_round_trips_and_plans_as_the_library_plays(trained):
    spec, target, path, policy = trained
    loaded = load_neural_policy(path)
    assert loaded.sizes == ("2x2",) and loaded.config == CONFIG and os.path.getsize(path) < 5 * 2**20
    for a, b in zip(jax.tree.leaves(loaded.params), jax.tree.leaves(policy.params)):
        np.testing.assert_array_equal(a, b)
    model = target.models[0]
    table = TableState.parse("PT,T;P,*", 2, 2)
    plan = plan_table(spec, model, table, Solver.POLICY, path)
    direct = run_controller(model, table, loaded.controller(model), Solver.POLICY)
    assert plan.done and [s.cell for s in plan.steps] == [s.cell for s in direct.steps]
    assert plan.total_s >= closed_form_plan(model, table).total_s - 1e-9


def test_it_is_refused_for_another_workplace_and_an_mlp_for_another_size(trained, tmp_path):
    _, _, path, _ = trained
    policy = load_neural_policy(path)
    with pytest.raises(PolicyFileError, match="workplace of cell 'panda'.*'ur5'"):
        policy.check_cell(load_cell("ur5"))
    policy.check_cell(load_cell("panda", 3, 3))  # the cells network serves any grid of its workplace
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(PolicyFileError, match="damaged"):
        load_neural_policy(damaged)
    from lvibra.learning.policy import read_policy

    with pytest.raises(PolicyFileError, match="is a one-arm neural policy: read it with .*load_neural_policy"):
        read_policy(path)  # the reader of the tabular and several-arm kinds names this kind and its reader


def test_same_seed_same_bytes_and_an_interrupted_run_resumes_to_them(trained, tmp_path):
    _, target, _, _ = trained
    first, again = tmp_path / "first.npz", tmp_path / "again.npz"
    train_neural(target, SHORT, first)
    with pytest.raises(TrainingInterrupted, match="interrupted after 12800 of 25600 environment steps"):
        train_neural(target, SHORT, again, progress=interrupt_at(1), checkpoint_every=0.0)
    assert not again.exists() and (tmp_path / "again.npz.checkpoint.npz").exists()
    train_neural(target, SHORT, again, resume=True)
    assert again.read_bytes() == first.read_bytes()
    assert not (tmp_path / "again.npz.checkpoint.npz").exists()


def test_a_checkpoint_resumes_only_its_own_run(trained, tmp_path):
    _, target, _, _ = trained
    path = tmp_path / "other.npz"
    with pytest.raises(TrainingInterrupted):
        train_neural(target, SHORT, path, progress=interrupt_at(1), checkpoint_every=0.0)
    with pytest.raises(PolicyFileError, match=r"checkpoint .* is of another run \(it differs in config\)"):
        train_neural(target, dataclasses.replace(SHORT, seed=2), path, resume=True)
    with pytest.raises(Exception, match="finds no checkpoint"):
        train_neural(target, SHORT, tmp_path / "none.npz", resume=True)


def test_sizes_are_parsed_or_refused_in_one_line():
    assert parse_sizes("2x2, 3x4") == ((2, 2), (3, 4))
    for bad in ("2x", "0x2", "9x9", "2x2,2x2", "three"):
        with pytest.raises(Exception, match="ROWSxCOLS|twice"):
            parse_sizes(bad)


def test_the_controller_never_takes_the_arm_back_to_a_state_it_was_in(trained):
    # With every output zero all actions of a state tie and the lowest index wins, so a greedy
    # network would go home -> c0 (T) -> c1 (P) -> c0 -> c1 ... for ever over "T,P;*,*".
    _, target, _, policy = trained
    flat = dataclasses.replace(policy, params=jax.tree.map(np.zeros_like, policy.params))
    model = target.models[0]
    plan = run_controller(model, TableState.parse("T,P;*,*", 2, 2), flat.controller(model), Solver.POLICY)
    assert plan.done and [(s.action.value, s.cell) for s in plan.steps] == \
        [("move", "c0"), ("move", "c1"), ("assemble", "c1")]


def test_the_attention_network_is_equivariant_to_the_cells_order_and_blind_to_padding():
    """Permuting the cells permutes the moves' Q-values and leaves assemble's and clean's as
    they are; padding the grid with dead cells changes none of them (random parameters, float32
    tolerance)."""
    from lvibra.learning.neural.neural_net import AttentionQNet

    rng = np.random.default_rng(0)
    n, net = 9, AttentionQNet(32)
    cell_x = rng.normal(size=(n, 10)).astype(np.float32)
    glob = rng.normal(size=7).astype(np.float32)
    live, here = np.ones(n, np.float32), np.eye(n, dtype=np.float32)[4]
    params = jax.jit(net.init)(jax.random.PRNGKey(0), cell_x, glob, live, here)
    apply = jax.jit(net.apply)  # one compilation per shape, not op by op
    q = np.asarray(apply(params, cell_x, glob, live, here))
    order = rng.permutation(n)
    permuted = np.asarray(apply(params, cell_x[order], glob, live, here[order]))
    np.testing.assert_allclose(permuted[:n], q[:n][order], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(permuted[n:], q[n:], rtol=1e-5, atol=1e-5)
    pad = 7
    padded = np.asarray(apply(params, np.concatenate([cell_x, rng.normal(size=(pad, 10)).astype(np.float32)]),
                                  glob, np.concatenate([live, np.zeros(pad, np.float32)]),
                                  np.concatenate([here, np.zeros(pad, np.float32)])))
    np.testing.assert_allclose(padded[:n], q[:n], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(padded[n + pad:], q[n:], rtol=1e-5, atol=1e-5)
    changed = glob.copy()
    changed[6] += 1.0  # the count of cells: the network does not read it
    np.testing.assert_array_equal(np.asarray(apply(params, cell_x, changed, live, here)), q)
