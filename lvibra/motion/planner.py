"""MotionPlanner: builds the moveTo / assemble / clean primitives of a cell.

Every joint target comes from IK, every step's duration from Ruckig, and every step is swept
for collisions with FCL before it is accepted. A straight joint move that collides is replaced
by lift, transfer and descend steps through via poses above its two ends, trying each height of
``motion.via_heights`` in turn.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from lvibra.cell.grid import Grid
from lvibra.cell.layout import PACK
from lvibra.cell.spec import CellSpec
from lvibra.collision.sweep import PathCheck, check_line
from lvibra.collision.world import CollisionWorld, Contact
from lvibra.errors import CollisionError
from lvibra.kinematics.ik import solve_ik
from lvibra.kinematics.robot import Robot, tool_down_rotation
from lvibra.motion.primitive import Step, StepKind
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_segment
from lvibra.motion.stats import BuildStats

Z = np.array([0.0, 0.0, 1.0])


class MotionPlanner:
    """Plans the primitives of one cell; keeps the statistics of the work it did."""

    def __init__(self, robot: Robot, world: CollisionWorld, spec: CellSpec | None = None) -> None:
        self.robot = robot
        self.world = world
        self.spec = spec or robot.spec
        self.grid = Grid.from_spec(self.spec)
        self.limits = RuckigLimits.from_joint_limits(robot.limits)
        self.period = self.spec.motion.period
        self.rotation = tool_down_rotation(self.spec.motion.tool_yaw)
        self.stats = BuildStats()

    # --- timed building blocks ------------------------------------------------------------

    def ik(self, xyz: np.ndarray, seeds: Sequence[np.ndarray], location: str, field: str = "") -> np.ndarray:
        """Joint configuration placing the tool, pointing down, at ``xyz`` [m]."""
        t0 = time.perf_counter()
        try:
            return solve_ik(
                self.robot, pin.SE3(self.rotation, np.asarray(xyz, dtype=float)), seeds,
                location=location, field=field,
            ).q
        finally:
            self.stats.ik_s += time.perf_counter() - t0
            self.stats.ik_calls += 1

    def step(self, label: StepKind, q0: np.ndarray, q1: np.ndarray, what: str) -> Step:
        """A Ruckig-timed rest-to-rest move step."""
        if np.array_equal(q0, q1):
            return Step(label, q0, q1, 0.0)
        t0 = time.perf_counter()
        try:
            segment = plan_segment(q0, q1, self.limits, self.period, what)
        finally:
            self.stats.ruckig_s += time.perf_counter() - t0
            self.stats.ruckig_calls += 1
        return Step(label, q0, q1, segment.duration, segment=segment)

    def dwell(self, label: StepKind, q: np.ndarray, seconds: float) -> Step:
        """A hold at ``q`` for ``seconds`` rounded up to whole sampling periods [s]."""
        k = int(np.ceil(seconds / self.period - 1e-9))
        return Step(label, q, q, k * self.period, dwell=True)

    def check(self, qa: np.ndarray, qb: np.ndarray, exempt: frozenset[str] = frozenset()) -> PathCheck:
        """Swept check of the joint line ``qa`` -> ``qb``."""
        t0 = time.perf_counter()
        result = check_line(self.world, qa, qb, exempt)
        self.stats.collision_s += time.perf_counter() - t0
        self.stats.collision_checks += result.checks
        return result

    def require_free(self, what: str, qa: np.ndarray, qb: np.ndarray, exempt: frozenset[str]) -> None:
        """Raise CollisionError if the line ``qa`` -> ``qb`` collides (no alternative exists)."""
        result = self.check(qa, qb, exempt)
        if result.contact is not None:
            raise CollisionError(what, result.contact.pair, f"at s = {result.s:.3f} of the step")

    # --- locations ------------------------------------------------------------------------

    def approach_xyz(self, cell: int) -> np.ndarray:
        """Tool position of cell ``cell``'s approach pose [m]."""
        return self.grid.centers[cell] + self.spec.motion.approach_height * Z

    def solve_locations(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """IK of every location: names, tool positions (L, 3) [m], joints (L, n) [rad].

        Seeds, in order: home, then the solutions of the cell's already-solved neighbours
        (left, above), so neighbouring cells get neighbouring postures.
        """
        home = self.robot.home
        layout = self.grid.layout
        names = list(layout.locations)
        xyz = np.empty((len(names), 3))
        qs = np.empty((len(names), self.robot.dof))
        xyz[layout.home_location] = self.robot.tool_pose(home).translation
        qs[layout.home_location] = home
        cols = self.grid.cols
        for i in range(self.grid.n_cells):
            r, c = divmod(i, cols)
            seeds = [home]
            if c > 0:
                seeds.append(qs[layout.location_of(i - 1)])
            if r > 0:
                seeds.append(qs[layout.location_of(i - cols)])
            at = layout.location_of(i)
            xyz[at] = self.approach_xyz(i)
            qs[at] = self.ik(xyz[at], seeds, names[at], "grid / motion.approach_height")
        pack = layout.pack_location
        xyz[pack] = np.array(self.spec.pack.position)
        qs[pack] = self.ik(xyz[pack], [home, *qs[layout.cell_locations]], PACK, "pack.position")
        return names, xyz, qs

    # --- primitives -----------------------------------------------------------------------

    def transfer(
        self,
        what: str,
        qa: np.ndarray,
        qb: np.ndarray,
        xyz_a: np.ndarray,
        xyz_b: np.ndarray,
    ) -> tuple[Step, ...]:
        """Collision-free steps from ``qa`` to ``qb``: straight, or through via poses."""
        straight = self.check(qa, qb)
        if straight.free:
            return (self.step(StepKind.MOVE, qa, qb, what),)
        for height in self.spec.motion.via_heights:
            va = self.ik(xyz_a + height * Z, [qa], f"via above {what} start", "motion.via_heights")
            vb = self.ik(xyz_b + height * Z, [qb, va], f"via above {what} end", "motion.via_heights")
            if all(self.check(a, b).free for a, b in ((qa, va), (va, vb), (vb, qb))):
                return (
                    self.step(StepKind.LIFT, qa, va, what),
                    self.step(StepKind.TRANSFER, va, vb, what),
                    self.step(StepKind.DESCEND, vb, qb, what),
                )
        contact = straight.contact or Contact("?", "?")
        raise CollisionError(what, contact.pair, f"tried via heights {list(self.spec.motion.via_heights)} m")

    def reverse(self, steps: tuple[Step, ...], what: str) -> tuple[Step, ...]:
        """The steps of a transfer run backwards (the same swept path, so no new check)."""
        return tuple(
            self.step(r.label, r.q0, r.q1, what) for r in (s.reversed() for s in reversed(steps))
        )

    def assemble_steps(self, cell: int, q_approach: np.ndarray) -> tuple[np.ndarray, tuple[Step, ...]]:
        """Descend, grasp, lift at ``cell``: the grasp configuration and the three steps."""
        name = self.grid.cell_names[cell]
        what = f"assemble {name}"
        grasp_xyz = self.grid.centers[cell] + self.spec.motion.grasp_height * Z
        q_grasp = self.ik(grasp_xyz, [q_approach], f"grasp at {name}", "motion.grasp_height")
        self.require_free(f"{what}: descend", q_approach, q_grasp, frozenset({f"part {name}"}))
        return q_grasp, (
            self.step(StepKind.DESCEND, q_approach, q_grasp, what),
            self.dwell(StepKind.GRASP, q_grasp, self.spec.motion.grasp_dwell),
            self.step(StepKind.LIFT, q_grasp, q_approach, what),
        )

    def place_steps(self, q_pack: np.ndarray) -> tuple[Step, ...]:
        """Descend into the pack bin, release, lift back to the pack pose."""
        p = self.spec.pack
        place_xyz = np.array(p.position) - p.place_depth * Z
        q_place = self.ik(place_xyz, [q_pack], "place at pack", "pack.place_depth")
        self.require_free("assemble: place", q_pack, q_place, frozenset())
        return (
            self.step(StepKind.PLACE, q_pack, q_place, "place"),
            self.dwell(StepKind.RELEASE, q_place, p.release_dwell),
            self.step(StepKind.LIFT, q_place, q_pack, "place"),
        )

    def clean_steps(self, cell: int, q_approach: np.ndarray) -> tuple[Step, ...]:
        """Descend to wipe height, wipe back and forth along world y, rise to the approach."""
        name = self.grid.cell_names[cell]
        what = f"clean {name}"
        c = self.spec.clean
        center = self.grid.centers[cell] + c.wipe_height * Z
        offsets = [0.0] + [s * c.amplitude for _ in range(c.strokes) for s in (1.0, -1.0)] + [0.0]
        exempt = frozenset({f"part {name}"})
        qs = [q_approach]
        for dy in offsets[:-1]:
            qs.append(self.ik(center + np.array([0.0, dy, 0.0]), [qs[-1]], f"wipe at {name}", "clean"))
        # The last stroke returns to the first wipe configuration, so the rise retraces the
        # descent exactly.
        qs += [qs[1], q_approach]
        labels = [StepKind.DESCEND] + [StepKind.WIPE] * (len(offsets) - 1) + [StepKind.RISE]
        steps = []
        for label, qa, qb in zip(labels, qs[:-1], qs[1:], strict=True):
            if label is not StepKind.RISE:  # the rise retraces the descent
                self.require_free(f"{what}: {label}", qa, qb, exempt)
            steps.append(self.step(label, qa, qb, what))
        return tuple(steps)
