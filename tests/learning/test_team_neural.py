"""The central neural learner of the game of the arms: a short run on panda2 2x2 finishes every
table with a piece close to the exact makespan and never below it, the same seed gives the
same parameters bit for bit, and the learner's arrays rebuild a learner that chooses the same.
On three arms (panda3) its network reads every other arm and plays allowed actions only."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from lvibra.cell.table import TableState
from lvibra.errors import ParameterError, PolicyFileError, TrainingInterrupted
from lvibra.learning.neural.dqn import NeuralConfig
from lvibra.learning.neural.team_neural import NeuralTeamLearner, train_team_neural
from lvibra.learning.solvers.team_plan import exact
from lvibra.learning.team_learner import LearnerKind, piece_tables
from lvibra.task.play import run
from tests.conftest import interrupt_at, team_for

pytestmark = pytest.mark.slow  # a 25 600-decision training run and the exact makespan of 240 tables

CONFIG = NeuralConfig(steps=25_600, envs=256, batch=256, updates=4, chunk=25, seed=0)
MEAN_BOUND = 1.03
"""Measured with CONFIG: mean 1.0152 over the 240 tables (worst 1.055). The run this test
trained before, 32 000 decisions at batch 512, gave 1.0165 (1.055) at 1.5 s a chunk against
0.9 s at batch 256; at batch 256, 32 000 decisions gave 1.0176 with seed 0 and 1.0157 with
seed 1, and batch 128 gave 1.0217."""


@pytest.fixture(scope="module")
def trained():
    team = team_for(2, 2)
    return team, train_team_neural(team, CONFIG)


@pytest.fixture(scope="module")
def plans(trained):
    team, learner = trained
    tables = piece_tables(2, 2)
    return [run(team, t, learner, "policy") for t in tables], [exact(team, t) for t in tables]


def test_greedy_play_finishes_every_table_near_the_exact_makespan(plans):
    learned, best = plans
    assert len(learned) == 240 and all(p.done for p in learned)
    ratio = np.array([p.total_s / b.total_s for p, b in zip(learned, best, strict=True)])
    assert ratio.mean() <= MEAN_BOUND
    assert np.all(ratio >= 1 - 1e-9)  # no plan beats the proven minimum


def test_the_learner_is_a_team_learner(trained):
    _, learner = trained
    assert learner.kind is LearnerKind.NEURAL and learner.n_values > 1000
    assert learner.curve["finished"][-1] == 1.0  # the held-out curve of its run


SHORT = dataclasses.replace(CONFIG, steps=12_800, seed=3)
"""Two chunks: short enough to train several times (for the same-seed and resume checks); only
its length and seed differ from CONFIG's, so it runs CONFIG's compiled program."""


@pytest.fixture(scope="module")
def short_run(trained):
    team, _ = trained
    return train_team_neural(team, SHORT)


def test_arrays_round_trip_to_the_same_choices(trained, plans):
    team, learner = trained
    arrays = learner.arrays()
    assert all(v.dtype == np.float32 for k, v in arrays.items() if k.startswith("param/"))
    rebuilt = NeuralTeamLearner.from_arrays(arrays, 2)
    assert rebuilt.config == CONFIG
    for table, plan in zip(piece_tables(2, 2)[::8], plans[0][::8], strict=True):
        again = run(team, table, rebuilt, "policy")
        assert [(a.arm, a.action, a.cell, a.t0) for a in again.steps] == \
               [(a.arm, a.action, a.cell, a.t0) for a in plan.steps]
    del arrays["param/params/stay_1/bias"]
    with pytest.raises(ValueError, match="do not fit a network of width 64"):
        NeuralTeamLearner.from_arrays(arrays, 2)


def test_options_are_checked():
    with pytest.raises(ParameterError, match="buffer_rows.*must exceed n_step = 8"):
        NeuralConfig(buffer_rows=8)
    with pytest.raises(ParameterError, match="lock_s"):
        NeuralConfig(lock_s=-1.0)
    with pytest.raises(ParameterError, match="architecture = 'mlp': the learner of several arms has the cells network"):
        train_team_neural(team_for(2, 2), NeuralConfig(architecture="mlp"))


def test_the_two_arm_policy_file_holds_it_and_refuses_another_game(trained, plans, tmp_path):
    from lvibra.cell.shared import load_shared_cell
    from lvibra.learning.policy import load_team_policy, read_policy
    from lvibra.learning.team_learn import save_team_policy
    from lvibra.learning.team_learner import TeamConfig

    team, learner = trained
    path = tmp_path / "neural2.npz"
    spec = load_shared_cell("panda2", 2, 2)
    save_team_policy(path, learner, spec, team, TeamConfig(1, seed=CONFIG.seed))
    policy = read_policy(path)
    assert policy.meta.learner is LearnerKind.NEURAL and policy.meta.observation == ()
    assert policy.meta.episodes == CONFIG.steps and policy.meta.alpha == CONFIG.learning_rate
    loaded = load_team_policy(path, spec, team)
    for table, plan in zip(piece_tables(2, 2)[::16], plans[0][::16], strict=True):
        assert run(team, table, loaded, "policy").total_s == plan.total_s
    with pytest.raises(PolicyFileError, match="learned on a 2x2 grid, not 3x2"):
        load_team_policy(path, load_shared_cell("panda2", 3, 2), team_for(3, 2))


def test_the_same_seed_gives_the_same_parameters_through_an_interruption(trained, short_run, tmp_path):
    # A run of SHORT's seed stopped after its first chunk and resumed from its checkpoint is
    # bit for bit the uninterrupted run: so its first chunk gave the same parameters (the same
    # seed, the same run), and the checkpoint's round trip lost nothing. Two chunks of 25
    # iterations of 256 games with their updates: any nondeterminism would show in them.
    team, _ = trained
    whole = short_run
    ckpt = tmp_path / "team.npz.checkpoint.npz"
    with pytest.raises(TrainingInterrupted, match="interrupted after 6400 of 12800 decisions"):
        train_team_neural(team, SHORT, interrupt_at(1), checkpoint=ckpt, checkpoint_every=0.0)
    assert ckpt.is_file()
    resumed = train_team_neural(team, SHORT, checkpoint=ckpt, resume=True)
    for a, b in zip(jax.tree.leaves(whole.params), jax.tree.leaves(resumed.params), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(whole.curve["mean_s"], resumed.curve["mean_s"])
    other = train_team_neural(team, dataclasses.replace(SHORT, seed=SHORT.seed + 1))  # not vacuous
    assert any(not np.array_equal(a, b) for a, b in zip(jax.tree.leaves(whole.params),
                                                         jax.tree.leaves(other.params), strict=True))
    with pytest.raises(PolicyFileError, match=r"is of another run \(it differs in config\)"):
        train_team_neural(team, NeuralConfig(steps=12_800, envs=256, updates=2, chunk=25, seed=4),
                          checkpoint=ckpt, resume=True)
    with pytest.raises(PolicyFileError, match=r"is of another run \(it differs in cells, game_digest\)"):
        train_team_neural(team_for(3, 2), SHORT, checkpoint=ckpt, resume=True)
    with pytest.raises(ParameterError, match="resume finds no checkpoint"):
        train_team_neural(team, SHORT, checkpoint=tmp_path / "none.npz", resume=True)


def test_the_network_of_three_arms_plays_allowed_actions_and_its_arrays_name_their_arms():
    """An untrained network on panda3 2x2 (its widths grow with the arms): greedy play chooses
    only what Team's mask allows at every decision; its arrays rebuild the same parameters for
    three arms and are refused for two."""
    from lvibra.learning.neural.team_jax import JaxTeam, to_jax
    from lvibra.learning.neural.team_neural_net import TeamArrays, TeamQNet, cell_features, features, global_features

    team = team_for(2, 2, "panda3")
    jt, ta = JaxTeam.of(team), TeamArrays.of(team)
    state = team.start(TableState.parse("P,PT;T,P"))
    cell_x, glob, here = jax.jit(features)(jt, ta, to_jax(state), np.int32(0), np.asarray(team.mask(state, 0)))
    assert cell_x.shape == (4, cell_features(3)) == (4, 35) and glob.shape == (global_features(3),) == (34,)
    net = TeamQNet(16)
    params = jax.tree.map(np.asarray, jax.jit(net.init)(jax.random.PRNGKey(0), cell_x, glob, here))
    learner = NeuralTeamLearner(dataclasses.replace(CONFIG, hidden=16), params)
    chosen = []

    def chooser(team, state, k, mask):
        action = learner(team, state, k, mask)
        assert mask[action], (state, k, action)
        chosen.append(action)
        return action

    run(team, TableState.parse("P,PT;T,P"), chooser, "policy")
    assert len(chosen) > 3
    again = NeuralTeamLearner.from_arrays(learner.arrays(), 3)  # the same parameters, leaf by leaf
    assert jax.tree.all(jax.tree.map(np.array_equal, again.params, learner.params))
    with pytest.raises(ValueError, match="do not fit a network of width 16 for 2 arms"):
        NeuralTeamLearner.from_arrays(learner.arrays(), 2)


@pytest.fixture(scope="module")
def searched(trained):
    """64 rollouts of the learner on every table with a piece."""
    from lvibra.learning.neural.team_search import rollouts

    team, learner = trained
    return [rollouts(learner, team, t, 64) for t in piece_tables(2, 2)]


def test_the_rollout_search_is_never_worse_than_the_policy_nor_better_than_the_minimum(trained, plans, searched):
    from lvibra.learning.neural.team_search import rollout_search
    from lvibra.task.play import record

    team, learner = trained
    learned, best = plans
    found = []
    for i, (table, own, minimum, r) in enumerate(zip(piece_tables(2, 2), learned, best, searched, strict=True)):
        # Rollout 0 is the policy's own play (its best first move, then greedy), as run plays it,
        # unless it was stopped later than the best finished one.
        found.append(team.seconds(int(r.ticks[r.best()])))
        assert team.seconds(int(r.ticks[0])) == own.total_s if r.done[0] else own.total_s > found[-1]
        assert minimum.total_s - 1e-9 <= found[-1] <= own.total_s
        if i % 8 == 0:  # the search's plan is its best rollout's, replayed through the game
            plan = rollout_search(learner, team, table, 64)
            assert plan.done and plan.total_s == found[-1]
            # Every rollout, sampled or not, replays (record refuses a decision that does not).
            for j in np.flatnonzero(r.done)[::5]:
                assert record(team, table, r.decided(int(j)), True, int(r.ticks[j]), "policy").total_s == \
                    team.seconds(int(r.ticks[j]))
    ratio = np.array(found) / [b.total_s for b in best]
    alone = np.array([p.total_s / b.total_s for p, b in zip(learned, best, strict=True)])
    assert ratio.mean() < alone.mean() and np.sum(ratio < alone - 1e-9) >= 10


def test_the_rollouts_start_with_every_first_move_then_sample_with_their_seed(trained, searched):
    from lvibra.learning.neural.team_search import rollouts

    team, learner = trained
    table = piece_tables(2, 2)[-1]
    r = searched[-1]
    start = team.start(table)
    allowed = np.flatnonzero(team.mask(start, 0))
    firsts = r.action[: len(allowed), 0]
    assert sorted(firsts.tolist()) == allowed.tolist() and np.all(r.arm[:, 0] == 0) and np.all(r.tick[:, 0] == 0)
    # The first-move rollouts are greedy after their first move: each is the policy's own play from there.
    best = team.seconds(int(r.ticks[r.best()]))
    for i, a in enumerate(firsts):
        again = run(team, table, _forcing(learner, int(a)), "policy")
        assert team.seconds(int(r.ticks[i])) == again.total_s if r.done[i] else again.total_s > best
    again, other = rollouts(learner, team, table, 64), rollouts(learner, team, table, 64, seed=1)
    np.testing.assert_array_equal(again.action, r.action)
    assert not np.array_equal(other.action[len(allowed):], r.action[len(allowed):])
    np.testing.assert_array_equal(other.action[: len(allowed)], r.action[: len(allowed)])


def _forcing(learner, first):
    """A chooser that takes ``first`` at its first decision, then the learner's choices."""
    calls = []

    def choose(team, state, k, mask):
        calls.append(k)
        return first if len(calls) == 1 else learner(team, state, k, mask)

    return choose


def test_the_search_count_and_temperature_are_checked(trained):
    from lvibra.learning.neural.team_search import rollout_search, rollouts

    team, learner = trained
    table = piece_tables(2, 2)[0]
    for bad in (0, 4097, True, 2.5):
        with pytest.raises(ParameterError, match="whole number of rollouts of the policy, 1 .. 4096"):
            rollout_search(learner, team, table, bad)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="a sampling temperature is a number of seconds > 0"):
            rollouts(learner, team, table, 8, temperature_s=bad)


def test_plan_searches_the_neural_policy_file_and_from_it_within_a_time_limit(trained, plans, searched, tmp_path, capsys):
    import json

    from lvibra.cell.shared import load_shared_cell
    from lvibra.cli.entry import main
    from lvibra.learning.team_learn import save_team_policy
    from lvibra.learning.team_learner import TeamConfig

    team, learner = trained
    path = tmp_path / "neural2.npz"
    save_team_policy(path, learner, load_shared_cell("panda2", 2, 2), team, TeamConfig(1, seed=CONFIG.seed))
    gains = [p.total_s - team.seconds(int(r.ticks[r.best()])) for p, r in zip(plans[0], searched, strict=True)]
    i = int(np.argmax(gains))
    table = piece_tables(2, 2)[i]
    assert gains[i] > 0  # a table where the search gains
    base = ("plan", "--cell", "panda2", "--rows", "2", "--cols", "2", "--table", str(table), "--solver", "policy",
            "--policy", str(path), "--json")
    for extra, expect in ((("--search", "64"), plans[0][i].total_s - gains[i]), (("--search", "64", "--time-limit", "60"),
                                                                          plans[1][i].total_s)):
        with pytest.raises(SystemExit) as exited:
            main([*base, *extra])
        out = capsys.readouterr().out
        assert exited.value.code in (0, None)
        assert json.loads(out)["total_s"] == pytest.approx(expect, abs=1e-9)


def test_the_learner_guided_beam_proves_the_minimum_and_its_bound_holds_when_cut_short(trained, plans):
    from lvibra.learning.neural.team_beam import beam_search

    team, learner = trained
    tables = piece_tables(2, 2)
    for table, minimum in list(zip(tables, plans[1], strict=True))[::12]:
        plan = beam_search(learner, team, table, 60.0)
        assert plan.optimal and plan.total_s == pytest.approx(minimum.total_s, abs=1e-9)
        assert plan.lower_bound_s == pytest.approx(minimum.total_s, abs=1e-9)
    # Cut short by a clock past its deadline after a few looks: its bound still never passes the
    # minimum, its plan is never below it, and it claims a proof only where they meet.
    claims = 0
    for table, own, minimum in list(zip(tables, plans[0], plans[1], strict=True))[::12]:
        looks = iter([0.0, *[0.0] * 3, *[1e9] * 10_000])
        plan = beam_search(learner, team, table, 1.0, clock=looks.__next__)
        assert plan.done and plan.lower_bound_s is not None
        assert plan.lower_bound_s - 1e-9 <= minimum.total_s <= plan.total_s + 1e-9 <= own.total_s + 2e-9
        assert plan.optimal == (plan.lower_bound_s >= plan.total_s - 1e-9)
        claims += not plan.optimal
    assert claims > 0  # the budget did cut some searches short


def test_the_beam_starts_from_the_incumbent_it_is_given(trained, plans):
    from lvibra.learning.neural.team_beam import beam_search
    from lvibra.learning.solvers.team_plan import search

    team, learner = trained
    table = piece_tables(2, 2)[100]
    found = search(team, team.start(table), 1_000_000)
    looks = iter([0.0, *[1e9] * 100])
    plan = beam_search(learner, team, table, 1.0, incumbent=found.best, clock=looks.__next__)
    assert plan.total_s == pytest.approx(plans[1][100].total_s, abs=1e-9)


def test_a_sweep_of_the_neural_learner_trains_the_run_train_team_neural_does(trained, short_run, tmp_path, monkeypatch):
    """A sweep's neural run on panda2 2x2 is the library's run of its options: the same
    parameters as SHORT's run (the sweep's options patched to SHORT's shape, so the program
    compiled for this file runs), and its row's figures are its policy's greedy play against
    the exact makespan."""
    from lvibra.learning.neural import team_neural
    from lvibra.learning.policy import read_policy
    from lvibra.learning.solvers.team_plan import exact
    from lvibra.scale.runner import Runner
    from lvibra.scale.sweep import SweepSpec, run_sweep
    from lvibra.scale.tables import evaluation_tables, table_of

    team, _ = trained
    monkeypatch.setattr(team_neural, "game_config", lambda **options: dataclasses.replace(SHORT, **options))
    spec = SweepSpec(cells=("panda2",), sizes=((2, 2),), learners=("neural",), steps=(SHORT.steps,),
                     seeds=(SHORT.seed,), tables=40)
    (row,) = run_sweep(spec, tmp_path, Runner("local"))
    assert row["run"] == f"panda2-2x2-neural-t{SHORT.steps}-s{SHORT.seed}" and row["learner"] == "neural"
    learner = read_policy(tmp_path / row["policy"], 2).learner
    for a, b in zip(jax.tree.leaves(learner.params), jax.tree.leaves(short_run.params), strict=True):
        np.testing.assert_array_equal(a, b)
    tables = [table_of(2, 2, c) for c in evaluation_tables(2, 2, 40, 0)]
    ratios = [p.total_s / exact(team, t).total_s for t in tables if (p := run(team, t, learner, "policy")).done]
    assert row["finished"] == pytest.approx(len(ratios) / 40) and row["ratio_mean"] == pytest.approx(np.mean(ratios))
