"""The control agent decodes its policy's actions with the cell's Layout."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, ParameterError
from lvibra.society.authority import MANIPULATOR, fixed_authority
from lvibra.society.cell import CellState
from lvibra.society.control import ControlAgent, as_controller
from lvibra.society.messages import Kind
from lvibra.society.society import SpecialAgent
from lvibra.society.workers import WorkerAgent

LAYOUT = Layout(2, 2)


def run(policy):
    cell = CellState(LAYOUT, np.ones((LAYOUT.n_locations, LAYOUT.n_cells)), 0, TableState.parse("PT,*;*,P"))
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True})
    control = ControlAgent(cell, policy)
    for agent in (WorkerAgent("cleaning", cell, True), WorkerAgent("assembly", cell, True), control):
        special.add(agent)
    special.society.deliver()
    return special, control


def test_the_policy_moves_on_paper_then_the_doer_gets_authority_and_the_goal():
    seen = []

    def policy(location, table):
        seen.append(location)
        return LAYOUT.move_action(3) if location == 0 else LAYOUT.assemble_action

    special, control = run(policy)
    assert control.decide() == "assembly" and seen == [0, LAYOUT.location_of(3)]
    special.society.deliver()
    assert special.society.authority.outranks(MANIPULATOR, "assembly", "cleaning")
    goal = [m for m in special.society.log if m.kind is Kind.GOAL][-1]
    assert (goal.receiver, goal.content) == ("assembly", {"cell": 3})
    assert special.society.agents["assembly"].work() == [3]


def test_clean_raises_the_cleaning_agent():
    special, control = run(lambda location, table: LAYOUT.move_action(0) if location == 0 else LAYOUT.clean_action)
    assert control.decide() == "cleaning"
    assert special.society.authority.outranks(MANIPULATOR, "cleaning", "assembly")


def test_any_object_with_act_is_a_policy_and_anything_else_is_not():
    class Policy:
        def act(self, location, table):
            return 0

    assert as_controller(Policy())(0, None) == 0
    with pytest.raises(ParameterError, match=r"^policy must be callable or have an act\(location, table\)"):
        as_controller(object())


@pytest.mark.parametrize(("action", "message"), [
    (LAYOUT.assemble_action, "away from the cells"),
    (LAYOUT.n_actions, "outside"),
])
def test_a_work_action_at_home_or_an_unknown_action_is_an_error(action, message):
    _, control = run(lambda location, table: action)
    with pytest.raises(LvibraError, match=message):
        control.decide()


def test_a_policy_that_only_moves_is_an_error():
    _, control = run(lambda location, table: 1)
    with pytest.raises(LvibraError, match="keeps moving"):
        control.decide()
