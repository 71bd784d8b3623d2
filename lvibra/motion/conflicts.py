"""Which activities of two arms sharing a table may run at the same time: the conflict table.

An arm's *activities* are its primitives (every moveTo, assemble, failed assemble and clean of
its motion model) and its rests (standing still at a location). Two activities of different
arms conflict when their swept volumes come closer than :data:`CLEARANCE`, whatever their
timing: the table is conservative (two motions that would pass each other at different moments
still conflict) and misses no contact. Every step of a primitive runs along a straight
joint-space line (:mod:`lvibra.motion.ruckig_adapter`), so its swept volume depends on the line
alone. The line is sampled by bisection until no point of any collision shape moves more than
:data:`SPACING` between neighbouring samples; every shape is taken as the capsule around its
segment (:attr:`CollisionWorld.moving_radii`), grown by ``SPACING + CLEARANCE / 2``. Two grown
sweeps that python-fcl finds apart are therefore at least ``CLEARANCE`` apart at every moment.
The arms' fixed shapes (their bases) belong to every one of their activities.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import fcl
import numpy as np

from lvibra.cell.layout import ActionKind, Layout, Outcome
from lvibra.errors import CacheError, CacheWarning, LvibraError
from lvibra.io import atomic_write_bytes, deterministic_npz, read_npz
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive

if TYPE_CHECKING:
    from lvibra.cell.spec import CellSpec
    from lvibra.collision.world import CollisionWorld

SPACING = 0.03
"""Most motion of any point of a collision shape between two swept samples [m]."""
CLEARANCE = 0.01
"""The least gap between two arms whose activities do not conflict [m]."""
_ACTS = {ActionKind.ASSEMBLE: 0, ActionKind.ASSEMBLE_FAIL: 1, ActionKind.CLEAN: 2}


@dataclass(frozen=True)
class Activities:
    """The one encoding of an arm's activities on a grid, for the conflict table and the game.

    ``0 .. L-1`` rest at location ``l``; ``L + l*N + j`` moveTo(c_j) from location ``l`` (the
    one to the cell the arm is over is the rest there); then assemble, failed assemble and
    clean at each cell, ``N`` each.
    """

    layout: Layout

    @property
    def n(self) -> int:
        """Number of activities: L + L*N + 3N."""
        L, N = self.layout.n_locations, self.layout.n_cells
        return L + L * N + 3 * N

    def rest(self, location: int) -> int:
        """Standing still at ``location``."""
        return location

    def move(self, location: int, cell: int) -> int:
        """moveTo(c_cell) from ``location``."""
        if self.layout.location_of(cell) == location:
            return self.rest(location)
        L, N = self.layout.n_locations, self.layout.n_cells
        return L + location * N + cell

    def act(self, kind: ActionKind, cell: int) -> int:
        """assemble, failed assemble or clean at ``cell``."""
        L, N = self.layout.n_locations, self.layout.n_cells
        return L + L * N + _ACTS[kind] * N + cell

    def of(self, location: int, outcome: Outcome) -> int:
        """The activity that executes ``outcome`` (of :meth:`Layout.apply`) from ``location``."""
        if not outcome.valid:
            return self.rest(location)
        if outcome.kind is ActionKind.MOVE:
            return self.move(location, outcome.cell)
        return self.act(outcome.kind, outcome.cell)

    def primitive(self, model: MotionModel, index: int) -> Primitive | None:
        """The primitive of activity ``index`` (None for a rest)."""
        L, N = self.layout.n_locations, self.layout.n_cells
        if index < L:
            return None
        if index < L + L * N:
            location, cell = divmod(index - L, N)
            return model.moves[location][cell]
        kind, cell = divmod(index - L - L * N, N)
        return (model.assembles, model.assemble_fails, model.cleans)[kind][cell]

    def name(self, index: int) -> str:
        """``"rest at pack"``, ``"move home->c3"``, ``"clean c4"``."""
        L, N = self.layout.n_locations, self.layout.n_cells
        if index < L:
            return f"rest at {self.layout.locations[index]}"
        if index < L + L * N:
            location, cell = divmod(index - L, N)
            return f"move {self.layout.locations[location]}->c{cell}"
        kind, cell = divmod(index - L - L * N, N)
        return f"{(ActionKind.ASSEMBLE, ActionKind.ASSEMBLE_FAIL, ActionKind.CLEAN)[kind]} c{cell}"


@dataclass(frozen=True)
class ConflictTable:
    """``table[a, b]``: activity ``a`` of the first arm and ``b`` of the second may not run at
    the same time (:class:`Activities` encoding for each arm's grid)."""

    arms: tuple[str, str]
    table: np.ndarray
    key: str = ""
    from_cache: bool = False

    def conflict(self, a: int, b: int) -> bool:
        """Whether activity ``a`` of the first arm conflicts with ``b`` of the second."""
        return bool(self.table[a, b])

    def to_export_dict(self, activities: Activities) -> dict[str, object]:
        """The ``cell export-model`` JSON: every activity's name, and the conflicting pairs."""
        names = [activities.name(i) for i in range(activities.n)]
        pairs = np.argwhere(self.table)
        return {"arms": list(self.arms), "clearance_m": CLEARANCE, "activities": names,
                "pairs": pairs.tolist(), "count": len(pairs), "of": int(self.table.size)}


def _capsule(a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(a.copy()))
    z = axis / length
    # x = helper x z, y = z x x, written out (np.cross costs microseconds of argument handling,
    # and a 3x3 table makes some 100 000 of these)
    x = np.array([0.0, -z[2], z[1]]) if abs(z[0]) < 0.9 else np.array([z[2], 0.0, -z[0]])
    x /= math.sqrt(x @ x)
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
    rotation = np.column_stack([x, y, z])
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(rotation, (a + b) / 2))


class _Sweeper:
    """The grown swept volume of each activity of one arm, as a python-fcl broadphase group."""

    def __init__(self, world: CollisionWorld, model: MotionModel) -> None:
        self.world = world
        self.model = model
        self.activities = Activities(model.layout)
        self.grow = SPACING + CLEARANCE / 2
        self._lines: dict[tuple[bytes, bytes], np.ndarray] = {}
        fixed = [s for s in world.shapes if s.joint == 0]
        self._fixed = [(s.axis[0], s.axis[1], s.radius) for s in fixed]
        self.groups: list[_Sweep] = []
        for index in range(self.activities.n):
            self.groups.append(self._group(self._ends(index)))

    def _ends(self, index: int) -> np.ndarray:
        """(K, M, 2, 3) the moving shapes' segment ends at every swept sample of an activity."""
        primitive = self.activities.primitive(self.model, index)
        if primitive is None:
            return self._line(self.model.location_q[index], self.model.location_q[index])
        return np.concatenate([self._line(s.q0, s.q1) for s in primitive.steps])

    def _line(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        from lvibra.collision.surface import (
            shape_segments,  # Pinocchio: only when a table is built
        )

        key = (q0.tobytes(), q1.tobytes())
        known = self._lines.get(key)
        if known is None:
            known = self._lines.get((key[1], key[0]))
        if known is not None:
            return known
        radii = self.world.moving_radii

        def at(s: float) -> tuple[np.ndarray, np.ndarray]:
            return shape_segments(self.world, q0 + s * (q1 - q0))

        samples = [at(0.0)]
        if not np.array_equal(q0, q1):
            end = at(1.0)
            stack = [(0.0, samples[0], 1.0, end)]
            samples.append(end)
            while stack:
                s0, p0, s1, p1 = stack.pop()
                trace = np.einsum("mij,mij->m", p0[1], p1[1])  # trace(R0^T R1) per shape
                angle = np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
                moved = np.linalg.norm(p1[0] - p0[0], axis=2).max(axis=1) + angle * radii
                if moved.max() <= SPACING:
                    continue
                sm = 0.5 * (s0 + s1)
                pm = at(sm)
                samples.append(pm)
                stack.append((sm, pm, s1, p1))
                stack.append((s0, p0, sm, pm))
        ends = np.array([e for e, _ in samples])
        self._lines[key] = ends
        return ends

    def _group(self, ends: np.ndarray) -> _Sweep:
        radii = self.world.moving_radii + self.grow
        objects = [_capsule(sample[m, 0], sample[m, 1], float(radii[m])) for sample in ends for m in range(len(radii))]
        objects += [_capsule(a, b, r + self.grow) for a, b, r in self._fixed]
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objects)
        manager.setup()
        K, M = ends.shape[:2]
        centres = np.concatenate([((ends[:, :, 0] + ends[:, :, 1]) / 2).reshape(-1, 3),
                                  np.reshape([(a + b) / 2 for a, b, _ in self._fixed], (-1, 3))])
        all_radii = np.concatenate([np.tile(radii, K), [r + self.grow for _, _, r in self._fixed]])
        sample = np.concatenate([np.repeat(np.arange(K), M), np.zeros(len(self._fixed), int)])
        points = ends.reshape(-1, 3)
        reach = float(radii.max())
        box = np.array([points.min(axis=0) - reach, points.max(axis=0) + reach])
        for a, b, r in self._fixed:
            box[0] = np.minimum(box[0], np.minimum(a, b) - r - self.grow)
            box[1] = np.maximum(box[1], np.maximum(a, b) + r + self.grow)
        return _Sweep(manager, objects, centres, all_radii, sample, box)


@dataclass(frozen=True)
class _Sweep:
    """One activity's grown swept volume: its capsules as python-fcl objects in a broadphase
    manager, their centres and radii (to choose the pair FCL tries first) and its bounding box."""

    manager: fcl.DynamicAABBTreeCollisionManager
    objects: list[fcl.CollisionObject]
    centres: np.ndarray
    """(P, 3) each capsule's centre, the midpoint of its segment."""
    radii: np.ndarray
    """(P,) each capsule's radius [m]."""
    sample: np.ndarray
    """(P,) the swept sample each capsule belongs to (0 for the arm's fixed shapes)."""
    box: np.ndarray
    """(2, 3) the lower and upper corners of a box around every capsule."""


WITNESS_STRIDES = (4, 1)
"""The swept samples searched for a first pair of capsules, coarse to fine: every fourth, then all."""


def _compute(first: _Sweeper, second: _Sweeper) -> np.ndarray:
    table = np.zeros((first.activities.n, second.activities.n), dtype=bool)
    request = fcl.CollisionRequest(num_max_contacts=1)
    boxes_b = np.array([g.box for g in second.groups])  # (B, 2, 3)
    for a, sweep in enumerate(first.groups):
        near = np.all((boxes_b[:, 0] <= sweep.box[1]) & (boxes_b[:, 1] >= sweep.box[0]), axis=1)
        for b in np.flatnonzero(near):
            table[a, b] = _in_contact(sweep, second.groups[b], request)
    return table


def _in_contact(first: _Sweep, second: _Sweep, request: fcl.CollisionRequest) -> bool:
    """Whether python-fcl finds a capsule of one sweep in contact with one of the other.

    Most pairs of activities that conflict overlap deeply, and FCL's broadphase visits some
    1 500 pairs of capsules whose boxes overlap before it meets one in contact. So FCL is first
    given one pair chosen in numpy: the one whose centres lie deepest within the sum of their
    radii (two such capsules touch, as two segments are no farther apart than their midpoints),
    searched over the samples of :data:`WITNESS_STRIDES`. Only when no centres are that close
    does the broadphase search both sweeps whole, so every entry of the table is FCL's: a
    contact it found, or its exhaustive search finding none.
    """
    ia, ib = _near(first, second), _near(second, first)
    for stride in WITNESS_STRIDES:
        sa, sb = ia[first.sample[ia] % stride == 0], ib[second.sample[ib] % stride == 0]
        if sa.size == 0 or sb.size == 0:
            continue
        ca, cb = first.centres[sa], second.centres[sb]
        gap2 = (ca * ca).sum(1)[:, None] + (cb * cb).sum(1)[None, :] - 2 * ca @ cb.T  # squared centre distances
        slack = (first.radii[sa, None] + second.radii[None, sb]) ** 2 - gap2
        best = int(np.argmax(slack))
        if slack.flat[best] > 1e-9:
            i, j = divmod(best, sb.size)
            if fcl.collide(first.objects[sa[i]], second.objects[sb[j]], request, fcl.CollisionResult()):
                return True
            break  # FCL does not confirm the pair: let the broadphase decide
    data = fcl.CollisionData(request=request)
    first.manager.collide(second.manager, data, fcl.defaultCollisionCallback)
    return bool(data.result.is_collision)


def _near(sweep: _Sweep, other: _Sweep) -> np.ndarray:
    """Indices of the capsules of ``sweep`` whose centres lie near enough ``other``'s box to be
    within the sum of the radii of a centre of ``other`` (all of which lie in its box)."""
    reach = (sweep.radii + other.radii.max())[:, None]
    return np.flatnonzero(np.all((sweep.centres >= other.box[0] - reach) & (sweep.centres <= other.box[1] + reach),
                                 axis=1))


def conflicts_key(models: tuple[MotionModel, MotionModel]) -> str:
    """SHA-256 over both arms' motion-model keys (which cover the cells, the code and the
    libraries) and the sweep's parameters."""
    text = json.dumps({"models": [m.key for m in models], "spacing": SPACING, "clearance": CLEARANCE,
                       "format": 1}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def build_conflicts(specs: tuple[CellSpec, CellSpec], models: tuple[MotionModel, MotionModel], arms: tuple[str, str],
                    cache: bool = True, cache_dir: Path | None = None) -> ConflictTable:
    """The conflict table of two arms (each a single-arm CellSpec with its motion model),
    read from the motion-model cache when it is there and sound, else computed and stored."""
    from lvibra.motion.cache import default_cache_dir

    key = conflicts_key(models)
    path = (cache_dir or default_cache_dir()) / f"conflicts-{key[:24]}.npz"
    shape = (Activities(models[0].layout).n, Activities(models[1].layout).n)
    if cache:
        try:
            if path.is_file():
                arrays = read_npz(path)
                table = arrays.get("conflicts")
                if table is None or table.shape != shape or table.dtype != np.bool_ or str(arrays.get("key")) != key:
                    raise CacheError(f"conflict table {path} does not fit this cell")
                return ConflictTable(arms, table, key, from_cache=True)
        except (CacheError, LvibraError, OSError, ValueError) as exc:
            warnings.warn(f"{exc}; rebuilding it", CacheWarning, stacklevel=2)
    table = compute_conflicts(specs, models)
    if cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, deterministic_npz({"conflicts": table, "key": np.array(key)}))
        except (OSError, LvibraError) as exc:
            warnings.warn(f"cannot write the conflict table at {path} ({exc}); going on without it",
                          CacheWarning, stacklevel=2)
    return ConflictTable(arms, table, key)


def compute_conflicts(specs: tuple[CellSpec, CellSpec], models: tuple[MotionModel, MotionModel]) -> np.ndarray:
    """(A0, A1) bool, computed with python-fcl (see the module docstring)."""
    from lvibra.collision.world import CollisionWorld
    from lvibra.kinematics.robot import Robot

    sweepers = []
    for spec, model in zip(specs, models):
        robot = Robot(spec)
        sweepers.append(_Sweeper(CollisionWorld(robot, spec), model))
    return _compute(sweepers[0], sweepers[1])
