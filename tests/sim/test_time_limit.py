"""The time limit is a hard limit of simulated time: the episode ends there, in the middle of a
motion, a brake or a hold, whatever the people do; before it, nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.sim.simulator import CellSimulator


@pytest.fixture(scope="module")
def simulator(panda_model):
    return CellSimulator(load_cell("panda"), panda_model)


TABLE = TableState.parse("PT,T;P,*")


@pytest.mark.parametrize("limit", [0.5, 1.0, 1.234, 4.0])
def test_the_task_stops_at_the_limit_in_the_middle_of_an_action(simulator, limit):
    full = simulator.run(TABLE, "fixed", humans_per_min=0.0)
    assert full.total_s > limit
    cut = simulator.run(TABLE, "fixed", humans_per_min=0.0, time_limit_s=limit)
    assert not cut.done and cut.total_s == pytest.approx(limit, abs=1e-9)
    assert cut.reason == f"time limit {limit:g} s reached with pieces left"
    # Everything that ended before the limit is what the full run did, to the millisecond.
    assert cut.actions == full.actions[: len(cut.actions)] and all(a["t1"] <= limit for a in cut.actions)
    trajectory, reference = cut.trajectory(), full.trajectory()
    assert trajectory.t[-1] == pytest.approx(limit, abs=1e-9)
    assert np.array_equal(trajectory.q, reference.q[: len(trajectory.q)])


def test_a_person_holding_the_arm_does_not_stretch_the_limit(simulator):
    # A person walks up early and holds the arm for seconds; the limit falls in the hold.
    visit = simulator.visit(0.2, 3, "T")
    held = simulator.run(TABLE, "fixed", intrusions=[visit])
    holds = [s for s in held.trajectory().segments if s.action == "hold"]
    assert holds, "the scripted visit should hold the arm"
    limit = round((holds[0].t0 + holds[0].t1) / 2, 3)
    cut = simulator.run(TABLE, "fixed", intrusions=[visit], time_limit_s=limit)
    assert cut.total_s == pytest.approx(limit, abs=1e-9) and not cut.done
    last = cut.trajectory().segments[-1]
    assert last.action == "hold" and last.t1 == pytest.approx(limit, abs=1e-9)
