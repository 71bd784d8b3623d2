"""The collision agent's sensing: nothing without a person; S_p of an arm at rest and in motion;
the look-ahead threshold; the closest approach kept only for task motion."""

from __future__ import annotations

import pytest

from lvibra.cell.spec import load_cell
from lvibra.collision.ssm import protective_separation_distance
from lvibra.sim.clock import Clock
from lvibra.sim.monitor import SLACK, Monitor
from lvibra.sim.piece import Piece
from lvibra.sim.simulator import CellSimulator


class Box:
    now = 0.0


class ArmIn:
    """An arm at local time ``t`` of ``piece``."""

    def __init__(self, piece, t):
        self.piece, self.t, self.q = piece, t, piece.state(t)[0]

    def retimed(self, override):
        return None  # no slower motion to offer: the monitor can only order a stop


class PersonAt:
    """A person standing still in the middle of a visit (or nobody)."""

    def __init__(self, sim, visit):
        self.sim, self.visit = sim, visit

    def body(self, k):
        if self.visit is None:
            return None
        human = self.sim.scene.humans[self.visit.cell]
        return human.body(human.posture(self.visit, self.visit.t_deed - 0.5))


@pytest.fixture(scope="module")
def sim(panda_model):
    return CellSimulator(load_cell("panda"), panda_model)


def piece_of(sim):
    step = sim.model.moves[0][0].steps[0]
    segment = sim.model.segment(step)
    return Piece(0, round(segment.duration / sim.model.period), "assembly", "move", "move home->c0", "home", "c0",
                 segment, step.q0)


def monitor(sim, t, visit):
    piece = piece_of(sim)
    return Monitor(sim.scene, ArmIn(piece, t), PersonAt(sim, visit), Clock(sim.model.period, sim.scene.tick_k, Box()))


def test_nobody_in_the_cell_means_nothing_to_sense(sim):
    assert monitor(sim, 0.1, None).measure() is None


def test_at_rest_s_p_has_no_robot_part_and_the_threshold_looks_one_tick_ahead(sim):
    m = monitor(sim, 0.0, sim.visit(0.0, 3, "P"))
    p = m.measure()
    safety = sim.spec.safety
    assert p.protective == pytest.approx(protective_separation_distance(safety, 0.0, 0.0))
    assert not p.moving and p.threshold > p.protective + safety.human_speed * safety.control_tick + SLACK - 1e-12
    assert m.separation.distance is None  # not in task motion: not kept


def test_in_motion_s_p_grows_and_the_closest_approach_is_kept(sim):
    m = monitor(sim, 0.3, sim.visit(0.0, 3, "P"))
    p = m.measure()
    rest = protective_separation_distance(sim.spec.safety, 0.0, 0.0)
    assert p.moving and p.protective > rest and p.threshold > p.protective
    assert m.separation.distance == p.distance and m.separation.margin == pytest.approx(p.distance - p.protective)
