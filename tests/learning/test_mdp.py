"""The tabulated MDP says what Layout.apply says, state by state; the scalar step is the same
effect with the motion model's durations."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.mdp import (
    ActionTimes,
    paper_mdp,
    reachable_configs,
    step,
    time_mdp,
)
from lvibra.learning.modes import Reward
from tests.conftest import model_for


@pytest.mark.parametrize("reward", ["time", "paper"])
def test_mdp_tables_equal_layout_apply_on_every_state_and_action(panda_model, reward):
    """The one check that the vectorised tables and the scalar effect agree."""
    mdp = time_mdp(panda_model) if reward == "time" else paper_mdp(4, "text", 2, 2)
    layout = mdp.layout
    assert mdp.mode is Reward(reward)
    assert (mdp.n_states, mdp.n_actions) == (layout.n_states, layout.n_actions)
    for s in range(mdp.n_states):
        location, table = mdp.decode(s)
        assert mdp.terminal[s] == table.done
        for a in range(mdp.n_actions):
            outcome = layout.apply(location, table, a)
            assert mdp.valid[s, a] == outcome.valid
            assert mdp.next_state[s, a] == mdp.state(outcome.location, outcome.table)
            if reward == "paper":
                continue
            if outcome.valid:
                seconds = panda_model.primitive(location, outcome).duration
                assert mdp.duration[s, a] == seconds and mdp.reward[s, a] == -seconds
            else:
                assert mdp.next_state[s, a] == s and mdp.duration[s, a] == mdp.invalid_cost_s


def test_step_is_layout_apply_with_the_primitives_duration(panda_model):
    mdp = time_mdp(panda_model)
    for s in range(0, mdp.n_states, 7):
        location, table = mdp.decode(s)
        for a in range(mdp.n_actions):
            result = step(panda_model, location, table, a)
            assert result.outcome == panda_model.layout.apply(location, table, a)
            assert result.valid == mdp.valid[s, a]
            assert mdp.state(result.location, result.table) == mdp.next_state[s, a]
            if result.valid:
                assert result.seconds == mdp.duration[s, a] == result.primitive.duration
            else:
                assert result.seconds == 0.0 and result.primitive is None


def test_semantics_of_each_action(panda_model):
    m = panda_model
    t = TableState.parse("PT,T;P,*")
    # assemble at P packs it and ends at pack
    r = step(m, 3, t, 4)
    assert (r.location, str(r.table), r.valid) == (5, "PT,T;*,*", True) and r.seconds == m.assemble_s[2]
    # assemble at PT fails: costs the attempt, changes nothing, stays
    r = step(m, 1, t, 4)
    assert (r.location, r.table, r.valid) == (1, t, True) and r.seconds == m.assemble_fail_s[0]
    # clean: PT -> P, T -> *, P stays P at the clean's cost
    assert str(step(m, 1, t, 5).table) == "P,T;P,*"
    assert str(step(m, 2, t, 5).table) == "PT,*;P,*"
    assert step(m, 3, t, 5).table == t and step(m, 3, t, 5).seconds == m.clean_s[2]
    # moveTo the cell the arm is over, assemble/clean at home or pack: nothing to do
    assert step(m, 1, t, 0).valid is False
    assert step(m, 0, t, 4).valid is False and step(m, 5, t, 5).valid is False


def test_invalid_actions_cost_the_longest_action(panda_model):
    times = ActionTimes.of(panda_model)
    expected = max(panda_model.move_s.max(), panda_model.assemble_s.max(), panda_model.clean_s.max())
    assert times.invalid_cost_s == expected == time_mdp(panda_model).invalid_cost_s
    assert paper_mdp(2).invalid_cost_s == 0.0


def test_paper_mdp_is_the_128_entry_table_of_section_6():
    mdp = paper_mdp(2)
    assert mdp.n_states * mdp.n_actions == 128 == 2 * 4**2 * 4
    assert mdp.valid.all()
    s = mdp.state(0, TableState.parse("P,T", 1, 2))
    assert list(mdp.reward[s]) == [-1, 0, 1, 0]  # move-first, move-last, assemble, clean
    text = paper_mdp(2, "text")
    assert list(text.reward[s]) == [-1, -1, 1, -1]
    s_pt = text.state(0, TableState.parse("PT,T", 1, 2))
    assert list(text.reward[s_pt]) == [-1, -1, -1, 1]
    assert not mdp.duration.any()


def test_paper_mdp_refuses_a_bad_grid_or_shaping():
    with pytest.raises(ParameterError, match=r"^shaping 'mine' is unknown; use one of: text, table1$"):
        paper_mdp(2, "mine")
    with pytest.raises(ParameterError, match=r"^n_cells = 5 is not the 4 cells of a 2x2 grid$"):
        paper_mdp(5, rows=2, cols=2)


def test_remaining_bound_is_for_the_time_reward_only():
    with pytest.raises(LvibraError, match="time reward only"):
        paper_mdp(2).remaining_bound()


def test_reachable_configurations_are_closed_and_complete():
    table = TableState.parse("PT,T;P,*")
    codes = reachable_configs(table)
    assert len(codes) == 3 * 2 * 2 * 1
    model = model_for("panda", 2, 2)
    sub = time_mdp(model, codes)  # raises if not closed under the actions
    full = time_mdp(model)
    assert not sub.full and full.full
    for s in range(sub.n_states):
        location, t = sub.decode(s)
        f = full.state(location, t)
        assert np.array_equal(sub.duration[s], full.duration[f])
    with pytest.raises(LvibraError, match="not closed under the actions"):
        time_mdp(model, np.array([table.encode()]))
