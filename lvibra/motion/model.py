"""MotionModel: the trajectory and duration of every action of a cell.

For a cell file and grid it holds ``moveTo(c)`` from every location to every cell, and
``assemble``, failed ``assemble`` and ``clean`` at every cell. :mod:`lvibra.motion.build`
builds it (IK, Ruckig, swept FCL checks) and :mod:`lvibra.motion.cache` keeps it on disk.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvibra.cell.layout import HOME, ActionKind, Layout, Outcome
from lvibra.errors import LvibraError, TrajectoryFormatError
from lvibra.motion.primitive import Primitive, Step
from lvibra.motion.ruckig_adapter import RuckigLimits, Segment, plan_segment
from lvibra.motion.stats import BuildStats
from lvibra.motion.trajectory import Trajectory, TrajectoryBuilder


@dataclass(frozen=True)
class MotionModel:
    """Every primitive of one cell and grid, with its duration."""

    cell: str
    robot_urdf: str
    tool_frame: str
    base_pose: tuple[float, ...]
    rows: int
    cols: int
    joint_names: tuple[str, ...]
    limits: RuckigLimits
    position_limits: tuple[np.ndarray, np.ndarray] = field(repr=False)
    """(lower, upper) joint positions [rad]."""
    period: float
    """Sampling period of the trajectories [s]."""
    locations: tuple[str, ...]
    location_xyz: np.ndarray = field(repr=False)
    """(L, 3) tool position of each location, world frame [m]."""
    location_q: np.ndarray = field(repr=False)
    """(L, n) joint configuration of each location [rad]."""
    moves: tuple[tuple[Primitive, ...], ...] = field(repr=False)
    """``moves[i][j]``: moveTo(c{j}) from ``locations[i]``."""
    assembles: tuple[Primitive, ...] = field(repr=False)
    assemble_fails: tuple[Primitive, ...] = field(repr=False)
    cleans: tuple[Primitive, ...] = field(repr=False)
    key: str = ""
    """Cache key this model was built or loaded under."""
    stats: BuildStats | None = field(default=None, compare=False, repr=False)
    """BuildStats of the build, or None when loaded from the cache."""
    _segments: dict[int, tuple[Step, Segment]] = field(default_factory=dict, init=False, compare=False, repr=False)

    def __getstate__(self) -> dict[str, object]:
        # Ruckig trajectories cannot be pickled or copied: a copy plans its segments again.
        state = dict(self.__dict__)
        state["_segments"] = {}
        return state

    @property
    def layout(self) -> Layout:
        """The encoding of this grid's locations and actions."""
        return Layout(self.rows, self.cols)

    @property
    def n_cells(self) -> int:
        """Number of grid cells N."""
        return self.rows * self.cols

    @property
    def cell_names(self) -> tuple[str, ...]:
        """``("c0", ..., "c{N-1}")``."""
        return self.layout.cell_names

    @property
    def from_cache(self) -> bool:
        """True when this model was read from the cache, not built."""
        return self.stats is None

    def location_index(self, name: str) -> int:
        """Index of a location name in :attr:`locations`."""
        try:
            return self.locations.index(name)
        except ValueError:
            raise LvibraError(
                f"unknown location {name!r}; locations: {', '.join(self.locations)}"
            ) from None

    def cell_index(self, name: str) -> int:
        """Index of a cell name (``"c3"`` -> 3)."""
        index = self.layout.cell_at(self.location_index(name))
        if not 0 <= index < self.n_cells:
            raise LvibraError(f"{name!r} is not a cell; cells: {', '.join(self.cell_names)}")
        return index

    @property
    def move_s(self) -> np.ndarray:
        """(L, N) seconds of moveTo(c{j}) from locations[i]."""
        return np.array([[p.duration for p in row] for row in self.moves])

    @property
    def assemble_s(self) -> np.ndarray:
        """(N,) seconds of a successful assemble at each cell (ends at pack)."""
        return np.array([p.duration for p in self.assembles])

    @property
    def assemble_fail_s(self) -> np.ndarray:
        """(N,) seconds of a failed assemble attempt at each cell."""
        return np.array([p.duration for p in self.assemble_fails])

    @property
    def clean_s(self) -> np.ndarray:
        """(N,) seconds of a clean at each cell."""
        return np.array([p.duration for p in self.cleans])

    def move(self, start: str, cell: str) -> Primitive:
        """The moveTo(``cell``) primitive from location ``start``."""
        return self.moves[self.location_index(start)][self.cell_index(cell)]

    def primitives(self) -> list[Primitive]:
        """Every distinct primitive: all moves, then assemble, failed assemble, clean."""
        out = [p for row in self.moves for p in row if p.start != p.end]
        return out + list(self.assembles) + list(self.assemble_fails) + list(self.cleans)

    def primitive(self, location: int, outcome: Outcome) -> Primitive:
        """The primitive that executes ``outcome`` (of :meth:`Layout.apply`) from ``location``."""
        if not outcome.valid:
            raise LvibraError(f"an action that does nothing at {self.locations[location]} has no motion")
        if outcome.kind is ActionKind.MOVE:
            return self.moves[location][outcome.cell]
        by_kind = {ActionKind.ASSEMBLE: self.assembles, ActionKind.ASSEMBLE_FAIL: self.assemble_fails,
                   ActionKind.CLEAN: self.cleans}
        return by_kind[outcome.kind][outcome.cell]

    def segment(self, step: Step) -> Segment | None:
        """The Ruckig segment of a move step (None for a step that holds still): the one the
        build planned, or, for a step read from the cache, planned once here and kept."""
        if step.holds:
            return None
        if step.segment is not None:
            return step.segment
        # Keyed by identity; the step is kept with its segment, so its id stays its own.
        known = self._segments.get(id(step))
        if known is None:
            known = (step, plan_segment(step.q0, step.q1, self.limits, self.period, step.label))
            self._segments[id(step)] = known
        return known[1]

    def trajectory(self, primitives: list[Primitive]) -> Trajectory:
        """Sample primitives that follow one another into one trajectory, a span per step."""
        builder = TrajectoryBuilder(self.joint_names, self.period)
        previous: Primitive | None = None
        for primitive in primitives:
            if previous is not None and not np.allclose(previous.q_end, primitive.q_start, atol=1e-9):
                raise TrajectoryFormatError(f"{primitive.label} does not start where {previous.label} ends")
            previous = primitive
            for step in primitive.steps:
                label = primitive.label if step.label == primitive.action else f"{primitive.label}: {step.label}"
                where = (label, primitive.action, primitive.start, primitive.end)
                segment = self.segment(step)
                if segment is None:
                    builder.hold(step.q0, round(step.duration / self.period), *where)
                else:
                    builder.add(*segment.sample(self.period), *where)
        return builder.build()

    def tour(self) -> list[Primitive]:
        """Every distinct primitive once, joined into one continuous motion from home.

        Where the next primitive starts elsewhere than the last one ended, a connecting motion
        (action ``"connect"``) is inserted: the model's own moveTo for a cell, or the reverse of
        home -> cell to go home. Each is a checked path, so the whole tour is collision-free
        and within limits end to end.
        """
        n = self.n_cells
        layout = self.layout
        order = list(self.moves[layout.home_location])
        for i in range(n):
            order += [p for p in self.moves[layout.location_of(i)] if p.start != p.end]
            order += [self.cleans[i], self.assemble_fails[i]]
        for i in range(n):
            order += [self.assembles[i], self.moves[layout.pack_location][(i + 1) % n]]
        out: list[Primitive] = []
        here = HOME
        for primitive in order:
            if here != primitive.start:
                if primitive.start == HOME:
                    out.append(self.move(HOME, here).reversed().relabelled(ActionKind.CONNECT))
                else:
                    out.append(self.move(here, primitive.start).relabelled(ActionKind.CONNECT))
            out.append(primitive)
            here = primitive.end
        return out

    # --- export ---------------------------------------------------------------------------

    def to_export_dict(self) -> dict[str, object]:
        """The ``cell export-model`` JSON (see README)."""
        return {
            "cell": self.cell,
            "robot_urdf": self.robot_urdf,
            "tool_frame": self.tool_frame,
            "base_pose": list(self.base_pose),
            "rows": self.rows,
            "cols": self.cols,
            "joint_names": list(self.joint_names),
            "limits": {
                "velocity": self.limits.velocity.tolist(),
                "acceleration": self.limits.acceleration.tolist(),
                "jerk": self.limits.jerk.tolist(),
            },
            "period_s": self.period,
            "locations": list(self.locations),
            "location_xyz": self.location_xyz.tolist(),
            "location_q": self.location_q.tolist(),
            "move_s": self.move_s.tolist(),
            "assemble_s": self.assemble_s.tolist(),
            "assemble_fail_s": self.assemble_fail_s.tolist(),
            "clean_s": self.clean_s.tolist(),
        }
