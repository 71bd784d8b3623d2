"""BuildStats: where the time of a motion-model build went."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class BuildStats:
    """Where the time of a motion-model build went."""

    ik_s: float = 0.0
    """Wall time in inverse kinematics [s]."""
    ik_calls: int = 0
    ruckig_s: float = 0.0
    """Wall time in Ruckig [s]."""
    ruckig_calls: int = 0
    collision_s: float = 0.0
    """Wall time in swept collision checks [s]."""
    collision_checks: int = 0
    """Configurations checked."""
    total_s: float = 0.0
    """Wall time of the whole build [s]."""
