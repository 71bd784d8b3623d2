"""Inverse kinematics: damped least squares with joint limits and deterministic seeds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from lvibra.errors import LvibraError, UnreachablePoseError
from lvibra.kinematics.robot import Robot


@dataclass(frozen=True)
class IKOptions:
    """Options of :func:`solve_ik`."""

    position_tolerance: float = 1e-4
    """Converged when the tool is this close to the target [m]."""
    rotation_tolerance: float = 1e-3
    """... and its orientation this close [rad]."""
    max_iterations: int = 300
    """Iterations per seed."""
    damping: float = 1e-3
    """Damping lambda of the least-squares step [m or rad]."""
    max_step: float = 0.3
    """Largest joint step per iteration, infinity norm [rad]."""
    posture_gain: float = 0.05
    """Null-space pull towards the seed, keeps redundant arms near their seed posture."""
    limit_margin: float = 1e-3
    """Distance kept from each joint's position limits [rad]."""

    def __post_init__(self) -> None:
        for name in ("position_tolerance", "rotation_tolerance", "damping", "max_step"):
            if not getattr(self, name) > 0:
                raise LvibraError(f"IKOptions.{name} = {getattr(self, name)} must be > 0")
        if self.max_iterations < 1:
            raise LvibraError(f"IKOptions.max_iterations = {self.max_iterations} must be >= 1")
        if not 0 <= self.posture_gain <= 1:
            raise LvibraError(f"IKOptions.posture_gain = {self.posture_gain} must be in [0, 1]")


@dataclass(frozen=True)
class IKResult:
    """A converged IK solution."""

    q: np.ndarray
    """Joint configuration [rad]."""
    position_error: float
    """Residual position error [m]."""
    rotation_error: float
    """Residual orientation error [rad]."""
    iterations: int
    """Iterations spent, over all seeds tried."""
    seed_index: int
    """Which seed converged."""


def pose_error(robot: Robot, q: np.ndarray, world_T_target: pin.SE3) -> tuple[np.ndarray, float, float]:
    """6-vector error (position, rotation; world-aligned) and its two norms [m], [rad]."""
    world_T_tool = robot.tool_pose(q)
    e_p = world_T_target.translation - world_T_tool.translation
    e_r = pin.log3(world_T_target.rotation @ world_T_tool.rotation.T)
    return np.concatenate([e_p, e_r]), float(np.linalg.norm(e_p)), float(np.linalg.norm(e_r))


def solve_ik(
    robot: Robot,
    world_T_target: pin.SE3,
    seeds: Sequence[np.ndarray],
    location: str = "target",
    field: str = "",
    options: IKOptions = IKOptions(),
) -> IKResult:
    """Joint configuration placing the tool frame at ``world_T_target``.

    Seeds are tried in the order given; the first that converges wins, so a caller that passes
    the same seeds always gets the same solution.

    Raises:
        UnreachablePoseError: no seed converged; it names ``location``, the best residual in
            mm and rad and the iterations spent.
    """
    lo = robot.limits.lower + options.limit_margin
    hi = robot.limits.upper - options.limit_margin
    n = robot.dof
    lam2 = options.damping**2
    best = (np.inf, np.inf)
    total = 0
    for index, seed in enumerate(seeds):
        q = np.clip(np.asarray(seed, dtype=float), lo, hi)
        posture = q.copy()
        for _ in range(options.max_iterations):
            total += 1
            err, e_p, e_r = pose_error(robot, q, world_T_target)
            if e_p + e_r < best[0] + best[1]:
                best = (e_p, e_r)
            if e_p <= options.position_tolerance and e_r <= options.rotation_tolerance:
                return IKResult(q, e_p, e_r, total, index)
            jac = robot.tool_jacobian(q)
            jjt = jac @ jac.T + lam2 * np.eye(6)
            dq = jac.T @ np.linalg.solve(jjt, err)
            if options.posture_gain and n > 6:
                # Redundant arm: drift towards the seed inside the task's null space.
                null = np.eye(n) - jac.T @ np.linalg.solve(jjt, jac)
                dq += null @ (options.posture_gain * (posture - q))
            step = np.max(np.abs(dq))
            if step > options.max_step:
                dq *= options.max_step / step
            q = np.clip(q + dq, lo, hi)
    target = world_T_target.translation
    raise UnreachablePoseError(location, best[0], best[1], total, len(seeds), field, target)
