"""CollisionWorld: the robot's collision model and the cell's fixtures as python-fcl objects.

The robot's shapes come from the URDF collision model Pinocchio loaded: spheres, cylinders,
capsules and boxes become the matching fcl primitives, meshes become ``fcl.BVHModel``. A
cylinder capped at both ends by spheres of its own radius (how panda_collision.urdf writes a
capsule) becomes one ``fcl.Capsule``: the same solid, one shape instead of three.

The environment is the table, the pack bin and one box per grid cell for the part that may lie
there. Self-collision is checked between links that are neither rigidly attached, adjacent in
the kinematic tree, nor listed as disabled in the SRDF.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import coal
import fcl
import numpy as np
import pinocchio as pin

from lvibra.cell.fixtures import fixture_boxes
from lvibra.cell.spec import CellSpec
from lvibra.errors import CellSpecError, LvibraError, RobotModelError
from lvibra.kinematics.robot import Robot


@dataclass
class RobotShape:
    """One fcl shape of the robot, placed by one Pinocchio geometry object."""

    name: str
    link: str
    joint: int
    """Pinocchio joint the shape moves with (0: fixed to the world)."""
    geometry_index: int
    """Index into the Pinocchio geometry model whose placement moves this shape."""
    geometry: fcl.CollisionGeometry
    obj: fcl.CollisionObject
    axis: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    """Two points in the frame of ``joint`` whose segment, swept by a sphere of ``radius``,
    holds the whole shape (a capsule's or cylinder's axis; a sphere's or box's centre twice)."""
    radius: float = 0.0
    """[m]"""


@dataclass(frozen=True)
class Contact:
    """The first colliding pair found at a configuration."""

    a: str
    b: str

    @property
    def pair(self) -> tuple[str, str]:
        """(robot shape's link, other object)"""
        return (self.a, self.b)


def _to_fcl(geometry: object) -> fcl.CollisionGeometry:
    """An fcl copy of a Pinocchio (coal) geometry."""
    if isinstance(geometry, coal.Sphere):
        return fcl.Sphere(geometry.radius)
    if isinstance(geometry, coal.Capsule):
        return fcl.Capsule(geometry.radius, 2 * geometry.halfLength)
    if isinstance(geometry, coal.Cylinder):
        return fcl.Cylinder(geometry.radius, 2 * geometry.halfLength)
    if isinstance(geometry, coal.Box):
        return fcl.Box(*(2 * np.asarray(geometry.halfSide)))
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), dtype=float)
        triangles = np.array(
            [[t[0], t[1], t[2]] for t in (geometry.tri_indices(i) for i in range(geometry.num_tris))],
            dtype=np.int64,
        )
        mesh = fcl.BVHModel()
        mesh.beginModel(len(vertices), len(triangles))
        mesh.addSubModel(vertices, triangles)
        mesh.endModel()
        return mesh
    raise RobotModelError(f"collision geometry {type(geometry).__name__} is not supported")


def _swept_sphere(shape: fcl.CollisionGeometry, geometry: Any) -> tuple[np.ndarray, float]:
    """A segment (two points, shape frame) and a radius whose swept sphere holds ``shape``."""
    if isinstance(shape, fcl.Capsule | fcl.Cylinder):
        half = np.array([0.0, 0.0, shape.lz / 2])
        return np.array([-half, half]), float(shape.radius)
    if isinstance(shape, fcl.Sphere):
        return np.zeros((2, 3)), float(shape.radius)
    if isinstance(shape, fcl.Box):
        return np.zeros((2, 3)), float(np.linalg.norm(shape.side) / 2)
    geometry.computeLocalAABB()  # a mesh: Pinocchio's (coal's) bounding sphere of it
    center = np.array(geometry.aabb_center, dtype=np.float64)
    return np.array([center, center]), float(geometry.aabb_radius)


def _capsule_caps(model: pin.GeometryModel) -> dict[int, list[int]]:
    """Cylinders whose two end caps are spheres of the same radius: cylinder -> [spheres]."""
    objects = model.geometryObjects
    merged: dict[int, list[int]] = {}
    used: set[int] = set()
    for i, cyl in enumerate(objects):
        if not isinstance(cyl.geometry, coal.Cylinder):
            continue
        axis = cyl.placement.rotation[:, 2]
        ends = [cyl.placement.translation + s * cyl.geometry.halfLength * axis for s in (1, -1)]
        caps = []
        for end in ends:
            for j, sph in enumerate(objects):
                if (
                    j not in used
                    and isinstance(sph.geometry, coal.Sphere)
                    and sph.parentFrame == cyl.parentFrame
                    and abs(sph.geometry.radius - cyl.geometry.radius) < 1e-9
                    and np.linalg.norm(sph.placement.translation - end) < 1e-9
                ):
                    caps.append(j)
                    break
        if len(caps) == 2:
            merged[i] = caps
            used.update(caps)
    return merged


_MAX_CONTACTS = 64
"""Contacts the broadphase collects before it stops (mesh pairs report one per triangle)."""


def _box(size: Iterable[float], center: Iterable[float]) -> tuple[fcl.Box, fcl.CollisionObject]:
    geometry = fcl.Box(*size)
    return geometry, fcl.CollisionObject(geometry, fcl.Transform(np.asarray(center, dtype=float)))


class CollisionWorld:
    """The robot and the cell as fcl objects, with collision and distance queries."""

    def __init__(self, robot: Robot, spec: CellSpec | None = None) -> None:
        spec = spec or robot.spec
        self.robot = robot
        self.shapes = self._robot_shapes(robot)
        self.moving = [s for s in self.shapes if s.joint != 0]
        self.moving_joints = sorted({s.joint for s in self.moving})
        """The joints that carry moving shapes."""
        self.moving_rows = np.array([self.moving_joints.index(s.joint) for s in self.moving])
        """Each moving shape's row in :attr:`moving_joints`."""
        self.moving_axes = np.array([s.axis for s in self.moving])
        """(M, 2, 3) the moving shapes' segments in their joints' frames [m]."""
        self.moving_radii = np.array([s.radius for s in self.moving])
        """(M,) their radii [m]."""
        self.self_pairs = self._self_pairs(robot)

        boxes = {b.name: _box(b.size, b.center) for b in fixture_boxes(spec)}
        self._env_geometry = {name: geometry for name, (geometry, _) in boxes.items()}
        self.environment: dict[str, fcl.CollisionObject] = {n: o for n, (_, o) in boxes.items()}
        self._geometry_owner: dict[int, RobotShape | str] = {id(s.geometry): s for s in self.moving}
        self._geometry_owner.update({id(self._env_geometry[n]): n for n in self.environment})
        self._env_manager = fcl.DynamicAABBTreeCollisionManager()
        self._env_manager.registerObjects(list(self.environment.values()))
        self._env_manager.setup()
        self._robot_manager = fcl.DynamicAABBTreeCollisionManager()
        self._robot_manager.registerObjects([s.obj for s in self.moving])
        self._robot_manager.setup()
        self._moving_objects = [(s.geometry_index, s.obj) for s in self.moving]
        self._placed_q: np.ndarray | None = None
        """The configuration the moving shapes stand at (None: not placed yet)."""
        self._request = fcl.CollisionRequest()
        self._broad_request = fcl.CollisionRequest(num_max_contacts=_MAX_CONTACTS)
        self.checks = 0
        """Configurations checked so far (for benchmarks)."""
        self._check_home()

    # --- construction ---------------------------------------------------------------------

    @staticmethod
    def _robot_shapes(robot: Robot) -> list[RobotShape]:
        model = robot.collision_model
        caps = _capsule_caps(model)
        skip = {j for pair in caps.values() for j in pair}
        shapes = []
        for i, obj in enumerate(model.geometryObjects):
            if i in skip:
                continue
            geometry = obj.geometry
            if i in caps:
                geometry = coal.Capsule(geometry.radius, 2 * geometry.halfLength)
            shape = _to_fcl(geometry)
            link = robot.model.frames[obj.parentFrame].name
            axis, radius = _swept_sphere(shape, geometry)
            axis = axis @ obj.placement.rotation.T + obj.placement.translation  # in the joint frame
            shapes.append(RobotShape(obj.name, link, int(obj.parentJoint), i, shape, fcl.CollisionObject(shape), axis, radius))
        if not shapes:
            raise RobotModelError(f"{robot.urdf} has no collision geometry")
        return shapes

    def _self_pairs(self, robot: Robot) -> list[tuple[RobotShape, RobotShape]]:
        parents = robot.model.parents
        disabled = robot.disabled_link_pairs
        pairs = []
        for i, a in enumerate(self.shapes):
            for b in self.shapes[i + 1 :]:
                if a.joint == b.joint or a.link == b.link:
                    continue  # rigidly attached
                if parents[a.joint] == b.joint or parents[b.joint] == a.joint:
                    continue  # adjacent links touch at their joint by construction
                if frozenset((a.link, b.link)) in disabled:
                    continue
                pairs.append((a, b))
        return pairs

    def _check_home(self) -> None:
        """The robot at home must not touch the fixtures: first the shapes fixed to the world
        (the base), then the moving links; the message names the field that placed the
        fixture it touches."""
        placements = self.robot.geometry_placements(self.robot.home)
        for shape in self.shapes:
            if shape.joint != 0:
                continue
            m = placements[shape.geometry_index]
            shape.obj.setTransform(fcl.Transform(m.rotation, m.translation))
            for name, obj in self.environment.items():
                if fcl.collide(shape.obj, obj, self._request, fcl.CollisionResult()):
                    raise self._fixture_error(f"the robot base ({shape.link})", name, base=True)
        contact = self.collision(self.robot.home)
        self.checks = 0  # counts the queries of planning, not this one
        if contact is None:
            return
        if contact.b in self.environment:
            raise self._fixture_error(
                f"the robot at robot.home ({contact.a})", contact.b, base=False
            )
        raise CellSpecError(
            f"robot.home puts {contact.a} into {contact.b} (a self-collision): change robot.home",
            field="robot.home",
            source=self.robot.spec.source or None,
        )

    def _fixture_error(self, what: str, fixture: str, base: bool) -> CellSpecError:
        """``what`` (the base, or a moving link at home) overlaps ``fixture``, blamed on the
        cell-file field that placed the fixture, or for the table on the robot's placement."""
        if fixture == "pack bin":
            field, fix = "pack.position", "move pack.position or make pack.bin_size smaller"
        elif fixture.startswith("pack bin of "):
            arm = fixture.removeprefix("pack bin of ")
            field, fix = "pack.position", f"move that arm's pack station ({arm}'s pack.position) or this arm"
        elif fixture.startswith("part "):
            field, fix = "grid.center", "move the grid (grid.center) or shrink grid.part_size"
        elif base:
            field = "robot.base_pose"
            fix = "move robot.base_pose or the table (table.center, table.size)"
        else:
            field = "robot.home"
            fix = "change robot.home or move the table (table.center, table.height)"
        return CellSpecError(
            f"{what} overlaps the {fixture}: {fix}", field=field,
            source=self.robot.spec.source or None,
        )

    # --- queries --------------------------------------------------------------------------

    def place(self, q: np.ndarray) -> np.ndarray:
        """Move the robot's shapes to configuration ``q``; returns their centres, (M, 3) [m]."""
        self._place(q)
        return np.array([shape.obj.getTranslation() for shape in self.moving]).reshape(len(self.moving), 3)

    def _place(self, q: np.ndarray) -> None:
        """Move the robot's shapes to configuration ``q``; nothing to do where they stand there
        already (only this method moves them)."""
        if self._placed_q is not None and np.array_equal(q, self._placed_q):
            return
        robot = self.robot
        pin.updateGeometryPlacements(robot.model, robot.data, robot.collision_model, robot.geometry_data, q)
        placements = robot.geometry_data.oMg
        for index, obj in self._moving_objects:
            m = placements[index]
            obj.setTransform(fcl.Transform(m.rotation, m.translation))
        self._robot_manager.update()
        self._placed_q = np.array(q, dtype=float)

    def collision(self, q: np.ndarray, exempt: frozenset[str] = frozenset()) -> Contact | None:
        """The first collision at ``q`` (with a fixture or the robot itself), or None.

        ``exempt`` names environment objects contact with which is allowed (the part being
        grasped or wiped).
        """
        self.place(q)
        return self._collision_at_placement(exempt)

    def _collision_at_placement(self, exempt: frozenset[str]) -> Contact | None:
        self.checks += 1
        # python-fcl hands broadphase callbacks fresh wrappers, so objects are told apart by
        # the identity of their geometries in the contacts of the default callback.
        data = fcl.CollisionData(request=self._broad_request)
        self._robot_manager.collide(self._env_manager, data, fcl.defaultCollisionCallback)
        contacts = data.result.contacts
        for contact in contacts:
            pair = [self._geometry_owner.get(id(contact.o1)), self._geometry_owner.get(id(contact.o2))]
            shape = next((p for p in pair if isinstance(p, RobotShape)), None)
            env = next((p for p in pair if isinstance(p, str)), None)
            if shape is not None and env is not None and env not in exempt:
                return Contact(shape.link, env)
        if len(contacts) >= _MAX_CONTACTS:
            # Every contact reported was an exempt one, and more may exist: check pairwise.
            for name, obj in self.environment.items():
                if name in exempt:
                    continue
                for shape in self.moving:
                    if fcl.collide(shape.obj, obj, self._request, fcl.CollisionResult()):
                        return Contact(shape.link, name)
        for a, b in self.self_pairs:
            if fcl.collide(a.obj, b.obj, self._request, fcl.CollisionResult()):
                return Contact(a.link, b.link)
        return None

    def distance_to(
        self, q: np.ndarray, obj: fcl.CollisionObject
    ) -> tuple[float, str]:
        """Smallest distance [m] from the robot at ``q`` to ``obj``, and the nearest link.

        Negative or zero when they touch.
        """
        self.place(q)
        best, link = np.inf, ""
        request = fcl.DistanceRequest()
        for shape in self.moving:
            result = fcl.DistanceResult()
            d = fcl.distance(shape.obj, obj, request, result)
            if d < best:
                best, link = d, shape.link
        return float(best), link

    def distance_to_group(self, q: np.ndarray, group: fcl.DynamicAABBTreeCollisionManager) -> float:
        """Smallest distance [m] from the robot's moving links at ``q`` to the objects of a
        set-up broadphase ``group`` (one C++ query for all pairs); <= 0 when they touch."""
        self._place(q)
        data = fcl.DistanceData(request=fcl.DistanceRequest())
        self._robot_manager.distance(group, data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)

    def min_distance(self, q: np.ndarray, exempt: frozenset[str] = frozenset()) -> tuple[float, str, str]:
        """Smallest distance [m] between the robot at ``q`` and any fixture: (d, link, fixture)."""
        best = (np.inf, "", "")
        for name, obj in self.environment.items():
            if name in exempt:
                continue
            d, link = self.distance_to(q, obj)
            if d < best[0]:
                best = (d, link, name)
        return best

    def add_obstacle(self, name: str, geometry: fcl.CollisionGeometry, world_T_obstacle: fcl.Transform) -> None:
        """Add a fixed obstacle (a fixture the cell file does not know) at a world pose."""
        if name in self.environment:
            raise LvibraError(f"obstacle {name!r} already exists; names in use: {', '.join(self.environment)}")
        obj = fcl.CollisionObject(geometry, world_T_obstacle)
        self.environment[name] = obj
        self._env_geometry[name] = geometry
        self._geometry_owner[id(geometry)] = name
        self._env_manager.registerObject(obj)
        self._env_manager.setup()

    def remove_obstacle(self, name: str) -> None:
        """Remove an obstacle added with :meth:`add_obstacle`."""
        if name not in self.environment:
            raise LvibraError(f"no obstacle {name!r}; obstacles: {', '.join(self.environment)}")
        obj = self.environment.pop(name)
        del self._geometry_owner[id(self._env_geometry.pop(name))]
        self._env_manager.unregisterObject(obj)
        self._env_manager.setup()
