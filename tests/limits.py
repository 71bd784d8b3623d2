"""Limit checks of sampled trajectories for the tests: lvibra.audit.limits, asserted."""

from __future__ import annotations

from lvibra.audit.limits import finite_difference_violations, limit_violations

__all__ = ["assert_within_limits", "finite_difference_violations"]


def assert_within_limits(trajectory, limits, lower, upper, resolution: float = 0.0) -> None:
    """Positions, velocity, acceleration and jerk inside their limits, reported and by finite
    differences (:func:`lvibra.audit.limits.limit_violations`)."""
    found = limit_violations(trajectory, limits, lower, upper, resolution)
    assert not found, "; ".join(found)
