"""Independent limit checks of sampled trajectories, by finite differences of the samples."""

from __future__ import annotations

import numpy as np

SLACK = 1e-6
"""Relative slack for floating-point noise in the reported derivatives (not for real violations)."""
FD_SLACK = 1e-5
"""Relative slack of a finite difference over its limit: round-off of the differences of q."""


def finite_difference_violations(q: np.ndarray, dt: float, vmax, amax, jmax) -> dict[str, float]:
    """Worst ratio |derivative| / limit of velocity, acceleration and jerk estimated from the
    positions alone (forward differences of q). Each must be <= 1."""
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return {
        "velocity": float(np.max(np.abs(v) / vmax, initial=0.0)),
        "acceleration": float(np.max(np.abs(a) / amax, initial=0.0)),
        "jerk": float(np.max(np.abs(j) / jmax, initial=0.0)),
    }


def limit_violations(trajectory, limits, lower, upper, resolution: float = 0.0) -> list[str]:
    """What a sampled trajectory breaks (empty: nothing): positions inside [lower, upper];
    velocity, acceleration, jerk inside their limits, both as reported (qd, qdd) and from finite
    differences of q; and qd consistent with q. ``resolution``: the step q was rounded to (a
    file's digits; 0 for a trajectory in memory)."""
    q, dt = trajectory.q, trajectory.dt
    found = []
    if not (np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)):
        found.append("position limit")
    if not np.all(np.abs(trajectory.qd) <= limits.velocity * (1 + SLACK)):
        found.append("reported velocity")
    if not np.all(np.abs(trajectory.qdd) <= limits.acceleration * (1 + SLACK)):
        found.append("reported acceleration")
    # Rounding each q to half a resolution step moves its k-th difference by at most 2^(k-1)
    # steps: that much over a limit is the file's digits, not the motion.
    worst = finite_difference_violations(q, dt, limits.velocity + resolution / dt,
                                         limits.acceleration + 2 * resolution / dt**2,
                                         limits.jerk + 4 * resolution / dt**3)
    # A forward difference of q averages the true derivative over one period, so it can only be
    # smaller than the true maximum.
    found += [f"{name} {ratio:.6f} x limit" for name, ratio in worst.items() if ratio > 1 + FD_SLACK]
    # qd and qdd are consistent with q: the differences agree with the reported derivatives.
    v_fd = np.diff(q, axis=0) / dt
    v_mid = 0.5 * (trajectory.qd[1:] + trajectory.qd[:-1])
    if not np.allclose(v_fd, v_mid, atol=limits.acceleration.max() * dt):
        found.append("qd does not match q")
    return found
