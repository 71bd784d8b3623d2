"""An independent audit of a simulated episode's safety, at 1 ms.

The distance between robot and person is computed here from scratch: the robot's capsules and
spheres are taken from Pinocchio's geometry placements, the person's capsules from the human
model, and their distance is the closest distance between two line segments minus the radii
(Ericson, Real-Time Collision Detection, 2005, section 5.1.9), vectorised with numpy. Nothing
of python-fcl or of the simulator's collision agent is used.
"""

from __future__ import annotations

import fcl
import numpy as np

from lvibra.collision.ssm import protective_separation_distance, robot_speed, stopping_distance


def segment_distances(p1, q1, p2, q2) -> np.ndarray:
    """Closest distances between segments p1-q1 and p2-q2, arrays (..., 3) broadcast."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    eps = 1e-12
    denom = a * e - b * b
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.where(denom > eps, denom, 1.0), 0, 1), 0.0)
    s = np.where(a <= eps, 0.0, s)
    t = np.where(e > eps, (b * s + f) / np.where(e > eps, e, 1.0), 0.0)
    # Clamp t to [0, 1] and recompute s for the clamped t.
    s_lo = np.where(a > eps, np.clip(-c / np.where(a > eps, a, 1.0), 0, 1), 0.0)
    s_hi = np.where(a > eps, np.clip((b - c) / np.where(a > eps, a, 1.0), 0, 1), 0.0)
    s = np.where(t < 0, s_lo, np.where(t > 1, s_hi, s))
    t = np.clip(t, 0, 1)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1)


def robot_capsules(world, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, radius) of every moving robot shape at ``q`` (spheres have a == b; a cylinder
    is replaced by the capsule around it, which can only make the audit stricter)."""
    placements = world.robot.geometry_placements(q)
    a, b, radius = [], [], []
    for shape in world.moving:
        m = placements[shape.geometry_index]
        g = shape.geometry
        if isinstance(g, fcl.Capsule | fcl.Cylinder):  # a cylinder inside its capsule: stricter
            half = 0.5 * g.lz * m.rotation[:, 2]
            a.append(m.translation - half)
            b.append(m.translation + half)
        elif isinstance(g, fcl.Sphere):
            a.append(m.translation)
            b.append(m.translation)
        else:
            raise TypeError(f"the audit handles capsules and spheres, not {type(g).__name__}")
        radius.append(g.radius)
    return np.array(a), np.array(b), np.array(radius)


def separation(world, q, posture, radii) -> float:
    """Distance [m] between the robot at ``q`` and a person's capsules (negative: overlap)."""
    ra, rb, rr = robot_capsules(world, q)
    ha = np.array([posture[n][0] for n in radii])
    hb = np.array([posture[n][1] for n in radii])
    hr = np.array(list(radii.values()))
    d = segment_distances(ra[:, None], rb[:, None], ha[None], hb[None]) - rr[:, None] - hr[None]
    return float(d.min())


def audit(sim, result, contact_stride: int = 10) -> dict[str, float]:
    """Check the episode sample by sample (every motion period, 1 ms).

    Returns the smallest d - S_p over the samples at which the arm moves in a task motion
    (not braking, not holding) while a person is in the cell [m], which must be >= 0; the
    smallest d at any time a person is in the cell, checked every ``contact_stride`` samples
    [m], which must be > 0; and how many samples were checked against S_p. S_p uses the
    per-joint Ruckig stop (``stopping_distance``), not the simulator's stop along the path.
    """
    trajectory = result.trajectory()
    robot, world = sim.robot, sim.world
    safety = sim.spec.safety
    index = trajectory.segment_index()
    kinds = np.array([s.action for s in trajectory.segments])[index]
    moving = np.any(trajectory.qd != 0.0, axis=1) & ~np.isin(kinds, ["brake", "hold"])
    worst_margin, worst_distance, checked = np.inf, np.inf, 0
    period = result.period
    for intrusion in result.intrusions:
        human = sim.humans[intrusion.cell]
        k0 = round(intrusion.t0 / period)
        k1 = min(round(intrusion.t1 / period), len(trajectory.t) - 1)
        for k in range(k0, k1 + 1):
            if not moving[k] and (k - k0) % contact_stride:
                continue
            t = float(trajectory.t[k])
            q, qd, qdd = trajectory.q[k], trajectory.qd[k], trajectory.qdd[k]
            d = separation(world, q, human.posture(intrusion, t), sim.radii)
            worst_distance = min(worst_distance, d)
            if not moving[k]:
                continue
            v_r = robot_speed(robot, q, qd)
            s_p0 = protective_separation_distance(safety, v_r, 0.0)
            if d - s_p0 > MAX_STOPPING_DISTANCE:
                continue  # d - S_p > 0 whatever the stop
            s_s = stopping_distance(robot, q, qd, qdd, sim.model.limits, 0.01)
            worst_margin = min(worst_margin, d - (s_p0 + s_s))
            checked += 1
    return {"margin": float(worst_margin), "distance": float(worst_distance), "checked": checked}


MAX_STOPPING_DISTANCE = 0.6
"""More than any point of the arm travels while it stops from any state inside its limits [m]
(measured: about 0.3 m from full speed)."""
