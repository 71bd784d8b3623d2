"""Layout: the encoding of locations, actions and states, and what an action does (DESIGN.md,
"Semantics"), written out here case by case as the independent statement it is checked against."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.layout import HOME, PACK, ActionKind, Layout, paper_q_table_size
from lvibra.cell.table import Content, TableState, config_digits, digit_value
from lvibra.errors import LvibraError, ParameterError

# content before -> (content after, arm goes to pack, primitive) for assemble and clean.
ASSEMBLE = {"*": ("*", False, "assemble_fail"), "P": ("*", True, "assemble"),
            "T": ("T", False, "assemble_fail"), "PT": ("PT", False, "assemble_fail")}
CLEAN = {"*": ("*", False, "clean"), "P": ("P", False, "clean"), "T": ("*", False, "clean"),
         "PT": ("P", False, "clean")}


def test_encoding_of_a_2x3_grid():
    layout = Layout(2, 3)
    assert layout.locations == (HOME, "c0", "c1", "c2", "c3", "c4", "c5", PACK)
    assert (layout.n_cells, layout.n_locations, layout.n_actions, layout.n_configs) == (6, 8, 8, 4**6)
    assert layout.home_location == layout.start_location == 0 and layout.pack_location == 7
    assert [layout.location_of(c) for c in range(6)] == [1, 2, 3, 4, 5, 6] == list(layout.cell_locations)
    assert [layout.cell_at(loc) for loc in range(8)] == [-1, 0, 1, 2, 3, 4, 5, -1]
    assert (layout.assemble_action, layout.clean_action, layout.move_action(4)) == (6, 7, 4)
    assert [layout.action_name(a) for a in (0, 5, 6, 7)] == ["move c0", "move c5", "assemble", "clean"]
    assert layout.step_limit == 70 and layout.steps_allowed(0) == 70 and layout.steps_allowed(3) == 3
    with pytest.raises(ParameterError, match="max_steps = -1 must be >= 0"):
        layout.steps_allowed(-1)
    with pytest.raises(LvibraError, match=r"action 8 is outside \[0, 8\)"):
        layout.action_kind(8)


def test_state_index_round_trips():
    layout = Layout(2, 2)
    for state in range(layout.n_states):
        location, config = layout.split(state)
        assert layout.state(location, config) == state and 0 <= location < layout.n_locations
    locations, configs = np.array([0, 5, 3]), np.array([7, 0, 255])
    assert list(layout.state(locations, configs)) == [7, 5 * 256, 3 * 256 + 255]


def test_configuration_codes_are_the_tables_encoding():
    rng = np.random.default_rng(4)
    for _ in range(50):
        table = TableState.random(3, 3, rng)
        code = table.encode()
        assert list(config_digits(np.array([code]), 9)[0]) == [int(c) for c in table.cells]
        assert TableState.decode(code, 3, 3) == table
        assert sum(digit_value(i, int(c)) for i, c in enumerate(table.cells)) == code


def test_paper_grid_has_no_stations():
    layout = Layout(1, 2, stations=False)
    assert layout.locations == ("c0", "c1") and layout.pack_location == -1 and layout.home_location == -1
    assert layout.q_table_size() == paper_q_table_size(2) == 2 * 4**2 * 4
    assert layout.valid_mask(0).all()  # every action is valid on the paper's grid
    table = TableState.parse("P,T")
    packed = layout.apply(0, table, layout.assemble_action)
    assert packed.location == 0 and str(packed.table) == "*,T"  # the arm stays over the cell


@pytest.mark.parametrize("content", ["*", "P", "T", "PT"])
def test_work_actions_do_what_the_design_says(content):
    layout = Layout(1, 2)
    table = TableState.parse(f"{content},P")
    for action, rule in ((layout.assemble_action, ASSEMBLE), (layout.clean_action, CLEAN)):
        after, to_pack, kind = rule[content]
        outcome = layout.apply(1, table, action)
        assert outcome.valid and outcome.cell == 0 and outcome.kind == kind
        assert str(outcome.table) == f"{after},P"
        assert outcome.location == (layout.pack_location if to_pack else 1)
        # The vectorised core says the same for this content.
        location, contents, valid = layout.effect(1, action, np.array([int(Content[_NAME[content]])]))
        assert valid and location[0] == outcome.location and Content(int(contents[0])).symbol == after


_NAME = {"*": "EMPTY", "P": "PIECE", "T": "TRASH", "PT": "PIECE_TRASH"}


def test_moves_and_invalid_actions():
    layout = Layout(2, 2)
    table = TableState.parse("PT,T;P,*")
    move = layout.apply(0, table, 2)
    assert (move.location, move.kind, move.cell, move.valid, move.table) == (3, ActionKind.MOVE, 2, True, table)
    stay = layout.apply(3, table, 2)  # moveTo the cell the arm is over does nothing
    assert not stay.valid and stay.location == 3 and stay.table == table
    for location in (layout.home_location, layout.pack_location):  # no cell to work at
        for action in (layout.assemble_action, layout.clean_action):
            outcome = layout.apply(location, table, action)
            assert not outcome.valid and outcome.location == location and outcome.table == table
        assert list(layout.valid_mask(location)) == [True] * 4 + [False, False]
    assert list(layout.valid_mask(layout.location_of(1))) == [True, False, True, True, True, True]
    with pytest.raises(LvibraError, match="has 3 cells but the grid has 4"):
        layout.apply(0, TableState.parse("P,T,*"), 0)
