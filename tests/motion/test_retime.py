"""Retiming a line segment on its path parameter (the speed override of SSM): it stays on the
checked line, ends where the segment ends at rest, keeps every joint within its limits (by
finite differences of the joined samples), and runs no faster than the override allows."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.errors import MotionError
from lvibra.motion import ruckig_adapter
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_path_retime, plan_segment
from tests.conftest import model_for
from tests.limits import finite_difference_violations

PERIOD = 0.001
LIMITS = RuckigLimits(np.array([2.0, 2.0, 2.0]), np.array([15.0, 7.5, 10.0]), np.array([7500.0, 3750.0, 5000.0]))
Q0, Q1 = np.array([0.0, -0.5, 0.3]), np.array([1.2, 0.4, -0.6])


def joined(segment, k: int, retimed):
    """Samples of ``segment`` up to step ``k``, then of ``retimed`` (its first sample dropped)."""
    head = segment.sample(PERIOD, k)[0]
    tail = retimed.sample(PERIOD)[0]
    return np.vstack([head, tail[1:]])


@pytest.mark.parametrize("override", [0.8, 0.4, 0.1])
@pytest.mark.parametrize("fraction", [0.0, 0.2, 0.5])
def test_a_retimed_segment_stays_on_its_line_within_the_limits_and_the_override(override, fraction):
    segment = plan_segment(Q0, Q1, LIMITS, PERIOD)
    k = round(fraction * segment.duration / PERIOD)
    retimed = plan_path_retime(segment, k * PERIOD, PERIOD, override)
    q = joined(segment, k, retimed)
    # On the line q0 + s (q1 - q0), s within [0, 1], ending at q1.
    d = Q1 - Q0
    s = (q - Q0) @ d / (d @ d)
    assert np.allclose(Q0 + np.outer(s, d), q, atol=1e-12)
    assert s.min() >= -1e-12 and s.max() <= 1 + 1e-12
    np.testing.assert_allclose(q[-1], Q1, atol=1e-9)
    worst = finite_difference_violations(q, PERIOD, LIMITS.velocity, LIMITS.acceleration, LIMITS.jerk)
    assert max(worst.values()) <= 1 + 1e-5, worst
    # Once it has braked into the override (at most a stop's time), the path speed keeps to it.
    sd = np.diff(s) / PERIOD
    settle = round(0.5 / PERIOD)
    limit = override * float(segment.path_limits.velocity[0])
    assert np.max(sd[k + settle:], initial=0.0) <= limit * (1 + 1e-6)
    assert retimed.duration >= segment.duration - k * PERIOD - 1e-9  # never faster than nominal


def test_the_nominal_override_from_rest_is_the_segment_itself():
    segment = plan_segment(Q0, Q1, LIMITS, PERIOD)
    retimed = plan_path_retime(segment, 0.0, PERIOD, 1.0)
    assert retimed.duration == pytest.approx(segment.duration, abs=PERIOD)


def test_a_bad_override_is_refused():
    segment = plan_segment(Q0, Q1, LIMITS, PERIOD)
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(MotionError, match=r"override is .*; it must be in \(0, 1\]"):
            plan_path_retime(segment, 0.1, PERIOD, bad)


def test_moves_of_a_fraction_of_a_milliradian_are_planned_on_their_line_within_the_limits(monkeypatch):
    """The rest of a step braked just short of its end can be far below a milliradian: Ruckig
    fails on such a move's path limits (1e4 and more), so plan_segment times it under those
    of a TINY_MOVE move. Seeded moves of 1e-6 to 1e-2 rad, some of which Ruckig fails on
    without that."""
    limits = model_for("panda", 2, 2).limits
    rng = np.random.default_rng(0)
    q0 = np.zeros(7)
    moves = [rng.normal(size=7) * 10 ** rng.uniform(-6, -2) for _ in range(300)]
    for d in moves:
        segment = plan_segment(q0, q0 + d, limits, PERIOD)
        q = segment.sample(PERIOD)[0]
        s = q @ d / (d @ d)
        assert np.allclose(np.outer(s, d), q, atol=1e-15) and s.min() >= -1e-12 and s.max() <= 1 + 1e-12
        np.testing.assert_allclose(q[-1], d, atol=1e-15)
        worst = finite_difference_violations(q, PERIOD, limits.velocity, limits.acceleration, limits.jerk)
        assert max(worst.values()) <= 1 + 1e-5, worst
    monkeypatch.setattr(ruckig_adapter, "TINY_MOVE", 0.0)
    failed = 0
    for d in moves:
        try:
            plan_segment(q0, q0 + d, limits, PERIOD)
        except MotionError:
            failed += 1
    assert failed > 0  # the moves include some Ruckig cannot time on their own path limits
