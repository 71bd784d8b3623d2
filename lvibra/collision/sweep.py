"""Swept collision checks along joint-space paths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.collision.world import CollisionWorld, Contact

DEFAULT_SPACING = 0.005
"""Largest motion of the tool (or any robot shape) between two checked samples [m]."""


@dataclass(frozen=True)
class PathCheck:
    """Outcome of a swept check."""

    contact: Contact | None
    """The first collision found, or None when the path is free."""
    s: float | None
    """Path parameter in [0, 1] of that collision."""
    checks: int
    """Configurations checked."""

    @property
    def free(self) -> bool:
        """True when no sample collides."""
        return self.contact is None


def check_line(
    world: CollisionWorld,
    qa: np.ndarray,
    qb: np.ndarray,
    exempt: frozenset[str] = frozenset(),
    spacing: float = DEFAULT_SPACING,
) -> PathCheck:
    """Check the straight joint-space line from ``qa`` to ``qb``.

    Samples are refined by bisection until neither the tool nor the centre of any robot shape
    moves more than ``spacing`` [m] between neighbouring checked samples. A rest-to-rest Ruckig
    segment with phase synchronisation runs exactly along this line, so this checks its every
    sampled configuration up to that spacing.
    """
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    robot = world.robot

    def points(s: float) -> tuple[Contact | None, np.ndarray]:
        q = qa + s * (qb - qa)
        centers = world.place(q)
        contact = world._collision_at_placement(exempt)
        tool = robot.tool_pose(q).translation
        return contact, np.vstack([centers, tool])

    checks = 0
    # Work list of (s0, p0, s1, p1) intervals whose end points are known free.
    contact, pa = points(0.0)
    checks += 1
    if contact:
        return PathCheck(contact, 0.0, checks)
    if np.array_equal(qa, qb):
        return PathCheck(None, None, checks)
    contact, pb = points(1.0)
    checks += 1
    if contact:
        return PathCheck(contact, 1.0, checks)
    stack = [(0.0, pa, 1.0, pb)]
    while stack:
        s0, p0, s1, p1 = stack.pop()
        if np.max(np.linalg.norm(p1 - p0, axis=1)) <= spacing:
            continue
        sm = 0.5 * (s0 + s1)
        contact, pm = points(sm)
        checks += 1
        if contact:
            return PathCheck(contact, sm, checks)
        # Push the second half first so the path is explored from qa forwards.
        stack.append((sm, pm, s1, p1))
        stack.append((s0, p0, sm, pm))
    return PathCheck(None, None, checks)
