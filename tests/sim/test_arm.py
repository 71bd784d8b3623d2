"""The arm turns a worker's decision into the motion model's jobs; a piece's stop is planned
once and ends at rest on the piece's line."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.layout import ActionKind
from lvibra.cell.table import TableState
from lvibra.sim.arm import Arm
from lvibra.sim.clock import Clock
from lvibra.sim.piece import Job, Piece
from lvibra.sim.timeline import Timeline
from lvibra.society.cell import CellState
from lvibra.society.workers import Work


class Box:
    now = 0.0


@pytest.fixture
def arm(panda_model):
    layout = panda_model.layout
    cell = CellState(layout, panda_model.move_s, layout.start_location, TableState.parse("P,*;*,*"))
    return Arm(panda_model, cell, Clock(panda_model.period, 10, Box()), Timeline(), surroundings=None)


def test_work_away_from_the_cell_is_a_move_then_the_action(arm, panda_model):
    move, assemble = arm.jobs(Work("assembly", ActionKind.ASSEMBLE, 2))
    assert (move.action, move.label, move.end_location) == (ActionKind.MOVE, "move home->c2", 3)
    assert move.steps == list(panda_model.moves[0][2].steps)
    assert (assemble.label, assemble.end_location) == ("assemble c2", panda_model.layout.pack_location)


def test_work_where_the_arm_is_needs_no_move(arm, panda_model):
    arm.cell.location = panda_model.layout.location_of(1)
    (clean,) = arm.jobs(Work("cleaning", ActionKind.CLEAN, 1))
    assert (clean.action, clean.end_location, clean.end) == (ActionKind.CLEAN, 2, "c1")
    assert clean.steps == list(panda_model.cleans[1].steps)


def test_a_stop_is_none_at_rest_planned_once_and_ends_at_rest_on_the_line(panda_model):
    step = panda_model.moves[0][0].steps[0]
    segment = panda_model.segment(step)
    period = panda_model.period
    piece = Piece(0, round(segment.duration / period), "assembly", "move", "move home->c0", "home", "c0",
                  segment, step.q0)
    assert piece.stop(0.0, period) is None
    t = 0.5 * segment.duration
    stop = piece.stop(t, period)
    assert stop is piece.stop(t, period)
    q0, d = piece.line()
    s = stop.path_state(stop.duration)
    assert s[0] <= 1.0 and s[1] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(stop.at(stop.duration)[0], q0 + s[0] * d)


def test_a_job_label_names_the_move_or_the_cell():
    assert Job("a", ActionKind.MOVE, 3, [], "pack", "c3", 4).label == "move pack->c3"
    assert Job("a", ActionKind.CLEAN, 3, [], "c3", "c3", 4).label == "clean c3"
