"""The workers decide where to act; what they look for is what their action changes."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.layout import ActionKind, Layout
from lvibra.cell.table import Content, TableState, after_assemble, after_clean
from lvibra.society.authority import MANIPULATOR, fixed_authority
from lvibra.society.cell import CellState
from lvibra.society.messages import Kind
from lvibra.society.society import SpecialAgent
from lvibra.society.workers import Work, WorkerAgent, has_work

LAYOUT = Layout(2, 2)


def cell_state(text: str, location: int = 0) -> CellState:
    """A 2x2 cell whose moves take longer the higher the target cell's index, except c3."""
    move_s = np.tile([1.0, 2.0, 3.0, 0.5], (LAYOUT.n_locations, 1))
    return CellState(LAYOUT, move_s, location, TableState.parse(text))


def society_with(cell: CellState, *names: str) -> tuple[SpecialAgent, dict[str, WorkerAgent]]:
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True})
    workers = {name: WorkerAgent(name, cell) for name in names}
    for worker in workers.values():
        special.add(worker)
    special.communicator.send(Kind.INFORM, "*", table=cell.table)
    special.society.deliver()
    return special, workers


@pytest.mark.parametrize("content", list(Content))
def test_a_worker_has_work_exactly_where_its_action_changes_the_cell(content):
    assert has_work(ActionKind.CLEAN, content) == (after_clean(content) != content)
    assert has_work(ActionKind.ASSEMBLE, content) == (after_assemble(content) != content)


def test_the_nearest_work_cell_is_chosen_and_where_the_arm_is_costs_nothing():
    cell = cell_state("P,T;P,PT")
    _, w = society_with(cell, "cleaning", "assembly")
    assert w["cleaning"].decide() == Work("cleaning", ActionKind.CLEAN, 3)  # c3 is the fastest move
    assert w["assembly"].decide() == Work("assembly", ActionKind.ASSEMBLE, 0)
    cell.location = LAYOUT.location_of(2)
    assert w["assembly"].decide() == Work("assembly", ActionKind.ASSEMBLE, 2)  # already there


def test_a_goal_comes_first_and_is_used_once():
    cell = cell_state("P,*;*,*")
    special, w = society_with(cell, "assembly")
    special.communicator.send(Kind.GOAL, "assembly", cell=3)
    special.society.deliver()
    assert w["assembly"].decide().cell == 3
    assert w["assembly"].decide().cell == 0


def test_a_worker_on_goals_only_has_no_work_of_its_own():
    cell = cell_state("P,*;*,*")
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True})
    worker = WorkerAgent("assembly", cell, on_goals_only=True)
    special.add(worker)
    assert worker.work() == [] and worker.decide() is None


def test_a_worker_keeps_its_work_unless_the_camera_showed_it_gone():
    cell = cell_state("P,*;*,*")
    special, w = society_with(cell, "assembly")
    worker = w["assembly"]
    worker.want_arm()
    special.society.deliver()
    seen = worker.world.facts["table"]
    work = worker.decide()
    assert worker.keeps(work, seen)
    special.communicator.send(Kind.INFORM, "*", table=TableState.parse("P,P;*,*"))
    special.society.deliver()
    assert worker.keeps(work, seen)  # changed elsewhere: the piece is still there
    special.communicator.send(Kind.INFORM, "*", table=TableState.parse("*,P;*,*"))
    special.society.deliver()
    assert not worker.keeps(work, seen)


def test_a_preempted_worker_does_not_act_after_its_move():
    cell = cell_state("P,T;*,*")
    special, w = society_with(cell, "assembly", "cleaning")
    w["assembly"].want_arm()
    special.society.deliver()
    seen = w["assembly"].world.facts["table"]
    work = w["assembly"].decide()
    w["cleaning"].want_arm()  # cleaning outranks assembly: rule 2
    special.society.deliver()
    assert special.society.protocol.holder(MANIPULATOR) == "cleaning"
    assert not w["assembly"].keeps(work, seen)


def test_off_the_path_the_nearest_cell_is_by_the_moves_from_where_the_arm_stopped():
    cell = cell_state("P,*;P,P", LAYOUT.location_of(0))
    _, w = society_with(cell, "assembly")
    assert w["assembly"].target() == 0  # at c0's location: no move
    cell.off_path, cell.off_path_s = np.zeros(7), np.array([0.9, 0.5, 0.7, 0.4])
    assert w["assembly"].target() == 3 and cell.seconds_to(0) == 0.9
    cell.arrive(cell.layout.location_of(2))
    assert cell.off_path is None and w["assembly"].target() == 2


def test_the_report_tells_the_table_and_gives_the_arm_back():
    cell = cell_state("P,*;*,*")
    special, w = society_with(cell, "assembly")
    worker = w["assembly"]
    worker.want_arm()
    special.society.deliver()
    assert worker.held == {MANIPULATOR}
    cell.table = TableState.parse("*,*;*,*")
    worker.report()
    special.society.deliver()
    assert special.society.protocol.holder(MANIPULATOR) is None
    informs = [m for m in special.society.log if m.kind is Kind.INFORM and m.sender == "assembly"]
    assert informs[-1].content["table"] == cell.table
