"""Table 1 of the paper reproduced by Q-learning on the two-cell grid."""

from __future__ import annotations

import pytest

from lvibra.learning.paper import ACTIONS, PAPER_BEST, PAPER_TABLE1, inferred_gamma, reproduce_table1

pytestmark = pytest.mark.slow  # 500 000 episodes of the paper's Q-learning (Table 1)


@pytest.fixture(scope="module")
def result():
    return reproduce_table1()  # the CLI's defaults: 500 000 episodes, seed 0


def test_gamma_is_inferred_from_the_table():
    assert inferred_gamma() == pytest.approx(0.9)


def test_best_action_of_each_state_matches_the_paper(result):
    for name, best in PAPER_BEST.items():
        values = result.states[name]
        for kind in ("learned", "exact"):
            assert max(ACTIONS, key=lambda a: values[a][kind]) == best, (name, kind)


def test_move_to_first_is_the_lowest_in_the_first_two_states(result):
    for name in ("P,T", "PT,T"):
        values = result.states[name]
        learned = {a: v["learned"] for a, v in values.items()}
        assert min(learned, key=learned.get) == "move_to_first", name
        # Exactly, it ties with assemble in [PT,T]: both cost -1 and leave the state as it is.
        assert all(values["move_to_first"]["exact"] <= v["exact"] + 1e-9 for v in values.values())


def test_learned_values_within_0_05_of_the_exact_q_star(result):
    for name, values in result.states.items():
        for action, v in values.items():
            assert v["learned"] == pytest.approx(v["exact"], abs=0.05), (name, action)
            assert v["paper"] == PAPER_TABLE1[name][action]


def test_exact_q_star_is_within_0_05_of_the_paper_with_the_table1_shaping(result):
    for name, values in result.states.items():
        for action, v in values.items():
            assert v["exact"] == pytest.approx(v["paper"], abs=0.05), (name, action)


def test_the_paper_claim_of_less_than_20000_iterations(result):
    assert result.greedy_optimal
    assert 0 < result.iterations < 20_000
    assert 0 < result.episodes_to_converge <= result.iterations
