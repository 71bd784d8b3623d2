"""The bounds that let the monitor skip the exact S_p (Monitor._threshold_bound, lever_arms)
are bounds: at every time step tried of moves of the Panda and the UR5 cells, S_p, the
robot speed and the one-tick threshold are at most their upper bounds, and S_p at least its
lower bound."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.collision.surface import lever_arms, surface_speed
from lvibra.sim.clock import Clock
from lvibra.sim.monitor import Monitor
from lvibra.sim.piece import Piece
from lvibra.sim.simulator import CellSimulator
from tests.conftest import model_for
from tests.sim.test_monitor import ArmIn, Box


class Nobody:
    def body(self, k):
        return None


@pytest.mark.slow
@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_the_bounds_are_never_below_the_exact_figures(cell):
    sim = CellSimulator(load_cell(cell, 2, 2), model_for(cell, 2, 2))
    rng = np.random.default_rng(7)
    arms = lever_arms(sim.scene.world)
    assert arms is not None and np.all(arms > 0)
    steps = [step for row in sim.model.moves for move in row for step in move.steps if not step.holds]
    period = sim.model.period
    for step in rng.choice(np.array(steps, dtype=object), size=min(30, len(steps)), replace=False):
        segment = sim.model.segment(step)
        n = round(segment.duration / period)
        piece = Piece(0, n, "assembly", "move", step.label, "a", "b", segment, step.q0)
        monitor = Monitor(sim.scene, ArmIn(piece, 0.0), Nobody(), Clock(period, sim.scene.tick_k, Box()))
        for k in sorted({0, 1, n - 1, n, *rng.integers(0, n, size=40).tolist()}):
            t = k * period
            bound = Piece(0, n, "assembly", "move", step.label, "a", "b", segment, step.q0)
            upper, least = monitor._look_bound(bound, t)
            exact = monitor._look(piece, t)
            assert least <= exact.protective <= upper.protective and exact.speed <= upper.speed
            q, qd, _ = piece.state(t)
            assert surface_speed(sim.scene.world, q, qd) <= float(np.abs(qd) @ arms) * (1 + 1e-9) + 1e-12
            s_bound, t_bound, s_least = monitor._threshold_bound(bound, t)
            now, threshold = monitor._threshold(piece, t)
            assert s_least <= now.protective <= s_bound and threshold <= t_bound
