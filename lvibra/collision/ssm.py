"""Speed-and-separation monitoring (ISO/TS 15066:2016, clause 5.5.4).

The protective separation distance

    S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r

is how close a human may come before the robot must be stopping: v_h the human's speed, v_r
the robot's, T_r the reaction and T_s the stopping time, S_s the robot's stopping distance, C
the intrusion distance, Z_d and Z_r the position uncertainties of human and robot.
"""

from __future__ import annotations

from lvibra.cell.spec import SafetySpec


def protective_separation_distance(
    safety: SafetySpec, robot_speed: float, stopping_distance: float, stopping_time: float | None = None
) -> float:
    """S_p [m] for a robot moving at ``robot_speed`` [m/s] that stops within
    ``stopping_distance`` [m], in ``stopping_time`` [s] (default: the cell file's T_s)."""
    t_s = safety.stopping_time if stopping_time is None else stopping_time
    return (
        safety.human_speed * (safety.reaction_time + t_s)
        + robot_speed * safety.reaction_time
        + stopping_distance
        + safety.intrusion_distance
        + safety.human_position_uncertainty
        + safety.robot_position_uncertainty
    )
