"""The two-arm learners (independent and central SMDP Q-learning) and their policy files, on
panda2 2x2, against the exact A* makespan and the game's own masks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, ParameterError, PolicyFileError
from lvibra.io import deterministic_npz, read_npz
from lvibra.learning.identity import RunIdentity
from lvibra.learning.policy import load_team_policy, read_policy
from lvibra.learning.solvers.team_plan import exact
from lvibra.learning.tabular.team_tabular import joint_view, own_view
from lvibra.learning.team_learn import save_team_policy, train
from lvibra.learning.team_learner import LearnerKind, TeamConfig, TeamLearner, check_grid, piece_tables
from lvibra.task.game import Team
from lvibra.task.play import run
from tests.conftest import team_for

FEW = ("P,T;PT,*", "PT,*;*,P", "*,P;P,T", "T,PT;*,T", "*,*;*,PT", "P,P;*,T")
"""Start tables of the central learner that must reach the exact optimum."""
FEW_EPISODES = 3_000
ALL_EPISODES = 2_000
"""Enough for greedy play to finish every table (not for the optimum)."""


@pytest.fixture(scope="module")
def team() -> Team:
    return team_for(2, 2)


@pytest.fixture(scope="module")
def spec():
    return load_shared_cell("panda2", 2, 2)


@pytest.fixture(scope="module")
def learners(team) -> dict[LearnerKind, TeamLearner]:
    """Each kind trained once on every table with a piece, with few episodes."""
    return {kind: train(team, kind, TeamConfig(ALL_EPISODES, seed=3))
            for kind in (LearnerKind.INDEPENDENT, LearnerKind.CENTRAL)}  # the tabular ones


def _checked(learner: TeamLearner, seen: list[bool]):
    """``learner`` as a Chooser that records whether each choice was in the mask."""
    def choose(team, state, k, mask):
        action = learner(team, state, k, mask)
        seen.append(bool(mask[action]))
        return action
    return choose


@pytest.mark.slow
def test_the_central_learner_reaches_the_exact_makespan_and_learns_its_value(team):
    learner = train(team, LearnerKind.CENTRAL, TeamConfig(FEW_EPISODES, seed=0, tables=FEW))
    for text in FEW:
        table = TableState.parse(text, 2, 2)
        best = exact(team, table).total_s
        assert run(team, table, learner, "policy").total_s == pytest.approx(best, abs=1e-9), text
        start = team.start(table)
        values = learner.tables[0][joint_view(start, 0)][team.mask(start, 0)]
        assert values.max() == pytest.approx(-best, abs=1e-6), text  # gamma = 1: Q* is minus the makespan


@pytest.mark.slow
def test_greedy_play_of_either_learner_finishes_every_table_within_the_masks(team, learners):
    for kind, learner in learners.items():
        seen: list[bool] = []
        plans = [run(team, table, _checked(learner, seen), kind.value) for table in piece_tables(2, 2)]
        assert len(plans) == 240 and all(p.done for p in plans), kind
        assert seen and all(seen), kind


def test_no_plan_beats_exact(team, learners):
    for table in (TableState.parse(t, 2, 2) for t in FEW):
        best = exact(team, table).total_s
        for learner in learners.values():
            assert run(team, table, learner, "policy").total_s >= best - 1e-9


def test_the_independent_observation_is_the_arms_own(team):
    start = team.start(TableState.parse("P,T;PT,P", 2, 2))
    state, _ = team.step(start, team.layout.move_action(0))  # west moves; east decides next
    other = state.arms[0]
    longer = state._replace(arms=(other._replace(left=other.left + 100), state.arms[1]))
    assert own_view(state, 1) == own_view(longer, 1)  # not the time the other's activity still runs
    assert joint_view(state, 1) != joint_view(longer, 1)
    assert own_view(state, 1) == (*state.table, state.arms[1].location, other.activity)


def test_training_is_deterministic_given_the_seed(team):
    def arrays(seed: int) -> dict[str, np.ndarray]:
        return train(team, LearnerKind.INDEPENDENT, TeamConfig(200, seed=seed)).arrays()

    first, again, other = arrays(5), arrays(5), arrays(6)
    assert first.keys() == again.keys() == {"states0", "q0", "states1", "q1"}
    assert all(np.array_equal(first[k], again[k]) for k in first)
    assert not all(first[k].shape == other[k].shape and np.array_equal(first[k], other[k]) for k in first)


def test_save_and_load_give_identical_choices_and_bytes(team, spec, learners, tmp_path):
    for kind, learner in learners.items():
        path, again = tmp_path / f"{kind}.npz", tmp_path / f"{kind}-again.npz"
        config = TeamConfig(ALL_EPISODES, seed=3)
        save_team_policy(path, learner, spec, team, config)
        save_team_policy(again, learner, spec, team, config)
        assert path.read_bytes() == again.read_bytes()
        loaded = load_team_policy(path, spec, team)
        assert loaded.kind is kind and loaded.n_values == learner.n_values
        for table in piece_tables(2, 2)[::7]:
            a, b = run(team, table, learner, "policy"), run(team, table, loaded, "policy")
            assert [x.to_dict() for x in a.steps] == [x.to_dict() for x in b.steps]
        meta = read_policy(path).meta
        assert (meta.learner, meta.identity.rows, meta.identity.cols, meta.identity.arms) == (kind, 2, 2, team.names)


@pytest.fixture(scope="module")
def policy_file(team, spec, learners, tmp_path_factory):
    path = tmp_path_factory.mktemp("team") / "central.npz"
    save_team_policy(path, learners[LearnerKind.CENTRAL], spec, team, TeamConfig(ALL_EPISODES, seed=3))
    return path


def _one_line(exc: pytest.ExceptionInfo) -> None:
    assert "\n" not in str(exc.value)


def test_a_policy_for_another_grid_cell_or_game_is_refused(team, spec, policy_file, tmp_path):
    policy = read_policy(policy_file)
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 1x2; .* rows = 2, cols = 2") as exc:
        policy.check(RunIdentity.of_game(load_shared_cell("panda2", 1, 2)))
    _one_line(exc)
    arrays = read_npz(policy_file)

    def forged(key: str):
        path = tmp_path / f"{key}.npz"
        path.write_bytes(deterministic_npz({**arrays, "meta": np.array(json.dumps(
            {**json.loads(str(arrays["meta"])), key: "0" * 64}))}))
        return path

    with pytest.raises(PolicyFileError, match="learned for cell 'panda2' with other values"):
        read_policy(forged("cell_digest")).check(RunIdentity.of_game(load_shared_cell("panda2", 2, 2)))
    with pytest.raises(PolicyFileError, match="learned on a game with other durations or conflicts"):
        load_team_policy(forged("game_digest"), spec, team)  # the same cell file, another motion code


@pytest.mark.parametrize(("change", "message"), [
    (lambda a, m: {"nothing": np.zeros(1)}, "is not an lvibra policy \\(it has no meta text\\)"),
    (lambda a, m: {**a, "meta": np.array("{")}, "its meta is not JSON"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "format": "lvibra-policy-1"}))}, "is a one-arm tabular policy"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "format": "x"}))}, "has format 'x'; expected"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "learner": "psychic"}))},
     r"not an lvibra policy \(learner 'psychic' is unknown; use one of: independent, central"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({k: v for k, v in m.items() if k != "seed"}))},
     r"not an lvibra policy \(no seed recorded\)"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "rows": "2"}))}, r"rows = '2' must be an integer in \[1, 8\]"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "epsilon": 10**400}))}, r"epsilon = 10{400} must be a number"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "n_actions": 6}))},
     "n_actions = 6 must be 8, the actions of an arm on the 2x2 grid"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "arms": ["west"]}))}, "arms = .* are not 2 to 4 arm names"),
    (lambda a, m: {**a, "meta": np.array(json.dumps({**m, "observation": ["table"]}))},
     "damaged: its observation table is not the central learner's on its grid"),
    (lambda a, m: {k: v for k, v in a.items() if k != "q0"}, "has no states0 and q0 arrays"),
    (lambda a, m: {**a, "q0": np.full_like(a["q0"], np.nan)}, "q0 holds values that are not finite"),
    (lambda a, m: {**a, "q0": a["q0"][:, :3]}, r"q0 \(\d+, 3\), not \(S, 18\) and \(S, 8\)"),
    (lambda a, m: {**a, "states0": np.repeat(a["states0"][:1], len(a["states0"]), axis=0)}, "lists a state twice"),
])
def test_a_damaged_or_foreign_file_is_refused_with_one_line(policy_file, tmp_path, change, message):
    arrays = read_npz(policy_file)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(deterministic_npz(change(arrays, json.loads(str(arrays["meta"])))))
    with pytest.raises(PolicyFileError, match=message) as exc:
        read_policy(bad, 2)  # as a command on a cell of two arms reads it
    _one_line(exc)


def test_missing_and_non_npz_files_are_refused(tmp_path):
    with pytest.raises(PolicyFileError, match="does not exist"):
        read_policy(tmp_path / "none.npz")
    text = tmp_path / "text.npz"
    text.write_text("not a zip")
    with pytest.raises(PolicyFileError, match="is damaged or not an lvibra npz file"):
        read_policy(text)


def test_options_and_grids_out_of_range_are_refused(team):
    for options, message in (({"episodes": 0}, "episodes = 0 must be"), ({"alpha": 0.0}, r"alpha = 0.0 must be .* \(0, 1\]"),
                             ({"epsilon": 2}, "epsilon = 2 must be"), ({"seed": -1}, "seed = -1 must be")):
        with pytest.raises(ParameterError, match=message):
            TeamConfig(**options)
    with pytest.raises(ParameterError, match="x cols = 3x3 is 9 cells; the tabular learners of several arms take at most 4"):
        check_grid(3, 3)
    with pytest.raises(ParameterError, match="learner 'joint' is unknown; use one of: independent, central"):
        train(team, "joint", TeamConfig(1))
    learner = train(team, LearnerKind.CENTRAL, TeamConfig(1))
    state = team.start(TableState.parse("P,*;*,*", 2, 2))
    with pytest.raises(LvibraError, match="west may do nothing now"):
        learner.act(team, state, 0, np.zeros(team.n_actions, dtype=bool))


def test_three_arms_learn_a_policy_that_two_arm_and_one_arm_cells_refuse_by_its_kind(team, tmp_path):
    three = team_for(2, 2, "panda3")
    spec3 = load_shared_cell("panda3", 2, 2)
    config = TeamConfig(episodes=500, seed=0)  # a few episodes: the file's kind is what is tested
    learner = train(three, LearnerKind.INDEPENDENT, config)
    state, _ = three.step(three.start(TableState.parse("P,PT;T,P")), three.layout.move_action(0))
    assert own_view(state, 2) == (*state.table, state.arms[2].location, state.arms[0].activity, state.arms[1].activity)
    assert len(learner.tables) == 3
    path = tmp_path / "three.npz"
    save_team_policy(path, learner, spec3, three, config)
    assert load_team_policy(path, spec3, three) is not None
    with pytest.raises(PolicyFileError, match=r"is a policy of 3 arms \(west, east, south\); this cell has 2 "
                                              r"\(west, east\) and needs a policy of its arms"):
        read_policy(path).check(RunIdentity.of_game(load_shared_cell("panda2", 2, 2)))
    with pytest.raises(PolicyFileError, match=r"is a three-arm policy \(independent learner\); this cell has two "
                                              r"arms and needs a policy of its two arms"):
        read_policy(path, 2)
    from lvibra.learning.solve import policy_controller
    from tests.conftest import model_for

    with pytest.raises(PolicyFileError, match=r"is a three-arm policy \(independent learner\); this cell has one "
                                              r"arm and needs a one-arm policy"):
        from lvibra.cell.spec import load_cell

        policy_controller(load_cell("panda", 2, 2), model_for("panda", 2, 2), path)
