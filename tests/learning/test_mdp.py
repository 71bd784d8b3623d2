"""The tabulated MDP agrees with the step semantics, state by state."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.table import TableState
from lvibra.learning.mdp import paper_mdp, reachable_configs, step, time_mdp
from tests.conftest import model_for


def test_time_mdp_matches_step_on_every_state_and_action(panda_model):
    mdp = time_mdp(panda_model)
    n = panda_model.n_cells
    assert mdp.n_states == (n + 2) * 4**n and mdp.n_actions == n + 2
    for s in range(mdp.n_states):
        location, table = mdp.decode(s)
        for a in range(mdp.n_actions):
            loc2, table2, seconds, valid = step(panda_model, location, table, a)
            assert mdp.valid[s, a] == valid
            if valid:
                assert mdp.next_state[s, a] == mdp.state(loc2, table2)
                assert mdp.duration[s, a] == pytest.approx(seconds, abs=0)
                assert mdp.reward[s, a] == -seconds
            else:
                assert mdp.next_state[s, a] == s and mdp.duration[s, a] == mdp.invalid_cost_s
        assert mdp.terminal[s] == table.done


def test_semantics_of_each_action(panda_model):
    m = panda_model
    t = TableState.parse("PT,T;P,*")
    # assemble at P packs it and ends at pack
    loc, after, sec, ok = step(m, 3, t, 4)
    assert (loc, str(after), ok) == (5, "PT,T;*,*", True) and sec == m.assemble_s[2]
    # assemble at PT fails: costs the attempt, changes nothing, stays
    loc, after, sec, ok = step(m, 1, t, 4)
    assert (loc, after, ok) == (1, t, True) and sec == m.assemble_fail_s[0]
    # clean: PT -> P, T -> *, P stays P at the clean's cost
    assert str(step(m, 1, t, 5)[1]) == "P,T;P,*"
    assert str(step(m, 2, t, 5)[1]) == "PT,*;P,*"
    assert step(m, 3, t, 5)[1] == t and step(m, 3, t, 5)[2] == m.clean_s[2]
    # moveTo the cell the arm is over, assemble/clean at home or pack: nothing to do
    assert step(m, 1, t, 0)[3] is False
    assert step(m, 0, t, 4)[3] is False and step(m, 5, t, 5)[3] is False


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


def test_reachable_configurations_are_closed_and_complete():
    table = TableState.parse("PT,T;P,*")
    codes = reachable_configs(table)
    assert len(codes) == 3 * 2 * 2 * 1
    model = model_for("panda", 2, 2)
    sub = time_mdp(model, codes)  # raises if not closed under the actions
    full = time_mdp(model)
    for s in range(sub.n_states):
        location, t = sub.decode(s)
        f = full.state(location, t)
        assert np.array_equal(sub.duration[s], full.duration[f])
