"""A human who reaches into the cell: capsules for torso, upper arm, forearm and hand.

The person stands at the far table edge (+x), facing the robot, in front of the column of the
cell they reach for, and leans over the edge (the shoulder above it). One intrusion: the
hand moves from its rest pose beside the body to just above a cell centre along a minimum-jerk
path, dwells there (adding or removing a part), and withdraws the same way. The arm is solved
in closed form at every instant: the shoulder is fixed, the wrist follows the hand, and the
elbow lies in the vertical plane through shoulder and wrist, bent downwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from lvibra.cell.spec import CellSpec
from lvibra.errors import LvibraError

UPPER_ARM = 0.30
"""Shoulder to elbow [m] (adult anthropometry, about the 50th percentile)."""
FOREARM = 0.28
"""Elbow to wrist [m]."""
HAND = 0.10
"""Wrist to fingertips [m]."""
CAPSULES = (("torso", 0.16), ("upper_arm", 0.05), ("forearm", 0.045), ("hand", 0.05))
"""Names and radii [m] of the capsules."""


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """The minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] (Flash and Hogan 1985)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


@dataclass(frozen=True)
class Intrusion:
    """One reach into the cell."""

    t0: float
    """When the hand starts to move [s]."""
    target: np.ndarray
    """Where the fingertips go, world frame [m]."""
    reach_s: float = 0.8
    """Duration of the reach, and of the withdrawal [s]."""
    dwell_s: float = 1.0
    """Time spent at the target [s]."""

    @property
    def t1(self) -> float:
        """When the hand is back at rest [s]."""
        return self.t0 + 2 * self.reach_s + self.dwell_s


class Human:
    """The geometry of a person at the far table edge, opposite the robot, standing at world
    y = ``y`` [m] (in front of the column they reach into)."""

    def __init__(self, spec: CellSpec, y: float | None = None) -> None:
        t = spec.table
        edge = t.center[0] + t.size[0] / 2
        y = t.center[1] if y is None else y
        self.shoulder = np.array([edge, y - 0.18, t.height + 0.40])  # the right shoulder
        self.hip = np.array([edge + 0.25, y, t.height - 0.30])
        self.neck = np.array([edge + 0.05, y, t.height + 0.50])
        self.rest = np.array([edge + 0.15, y - 0.22, t.height - 0.05])  # fingertips beside the body

    def hand_position(self, intrusion: Intrusion, t: float) -> np.ndarray:
        """Fingertip position at time ``t`` [s]."""
        out = min_jerk((t - intrusion.t0) / intrusion.reach_s)
        back = min_jerk((t - intrusion.t0 - intrusion.reach_s - intrusion.dwell_s) / intrusion.reach_s)
        weight = out - back
        return self.rest + weight * (intrusion.target - self.rest)

    def segments(self, fingertip: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Capsule end points of the posture whose fingertips are at ``fingertip``."""
        reach = fingertip - self.shoulder
        horizontal = np.array([reach[0], reach[1], 0.0])
        direction = reach / max(np.linalg.norm(reach), 1e-9)
        wrist = fingertip - HAND * direction
        d_vec = wrist - self.shoulder
        d = float(np.linalg.norm(d_vec))
        if d > UPPER_ARM + FOREARM - 1e-6:
            raise LvibraError(
                f"a human cannot reach {np.round(fingertip, 3).tolist()}: "
                f"{d + HAND:.3f} m from the shoulder, arm length {UPPER_ARM + FOREARM + HAND:.2f} m"
            )
        # Elbow on the circle of intersection, in the vertical plane, below the chord.
        along = (UPPER_ARM**2 - FOREARM**2 + d * d) / (2 * d)
        height = np.sqrt(max(UPPER_ARM**2 - along**2, 0.0))
        unit = d_vec / d
        side = np.cross(unit, [0.0, 0.0, 1.0]) if np.linalg.norm(horizontal) > 1e-9 else np.array([0.0, 1.0, 0.0])
        down = np.cross(side / max(np.linalg.norm(side), 1e-9), unit)
        if down[2] > 0:
            down = -down
        elbow = self.shoulder + along * unit + height * down
        return {
            "torso": (self.hip, self.neck),
            "upper_arm": (self.shoulder, elbow),
            "forearm": (elbow, wrist),
            "hand": (wrist, fingertip),
        }

    @staticmethod
    def collision_objects(segments: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, fcl.CollisionObject]:
        """fcl capsules along the segments."""
        out = {}
        for name, radius in CAPSULES:
            a, b = segments[name]
            axis = b - a
            length = float(np.linalg.norm(axis))
            rotation = _rotation_to(axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0]))
            out[name] = fcl.CollisionObject(
                fcl.Capsule(radius, length), fcl.Transform(rotation, 0.5 * (a + b))
            )
        return out


def _rotation_to(z: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``z`` (fcl capsules lie along z)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def intrusion_schedule(rate_per_min: float, horizon_s: float, targets: np.ndarray, rng: np.random.Generator) -> list[Intrusion]:
    """Seeded Poisson arrivals at ``rate_per_min`` over ``horizon_s``, each at a random cell
    (``targets``: (N, 3) fingertip targets), one person at a time."""
    if rate_per_min < 0:
        raise LvibraError(f"human rate {rate_per_min} per minute must be >= 0")
    out: list[Intrusion] = []
    t = 0.0
    while rate_per_min > 0:
        t += float(rng.exponential(60.0 / rate_per_min))
        if t >= horizon_s:
            break
        intrusion = Intrusion(t, targets[int(rng.integers(len(targets)))])
        out.append(intrusion)
        t = intrusion.t1  # the next person comes after this one has left
    return out
