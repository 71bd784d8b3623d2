"""FCL world: obstacles on a path are found, free paths are free, self-collision agrees with
Pinocchio's own collision engine (coal) on the same URDF."""

from __future__ import annotations

import coal
import fcl
import numpy as np
import pinocchio as pin
import pytest

from lvibra.cell.spec import CellSpec, load_cell
from lvibra.collision.sweep import check_line
from lvibra.collision.world import CollisionWorld
from lvibra.errors import CellSpecError, CollisionError
from lvibra.kinematics.robot import Robot
from lvibra.motion.planner import MotionPlanner
from tests.conftest import robot_for


def box(size, center) -> tuple[fcl.Box, fcl.Transform]:
    return fcl.Box(*size), fcl.Transform(np.asarray(center, dtype=float))


@pytest.fixture()
def panda():
    robot = Robot(load_cell("panda", 3, 3))
    world = CollisionWorld(robot)
    planner = MotionPlanner(robot, world)
    names, xyz, qs = planner.solve_locations()
    return robot, world, planner, dict(zip(names, zip(xyz, qs)))


def test_shipped_cells_are_collision_free_at_home():
    for cell in ("panda", "ur5", "xarm7"):
        robot = robot_for(cell, 2, 2)
        assert CollisionWorld(robot).collision(robot.home) is None


def test_box_across_a_path_is_detected_and_a_clear_path_is_not(panda):
    _robot, world, _planner, at = panda
    (xa, qa), (xb, qb) = at["c0"], at["c6"]
    assert check_line(world, qa, qb).free
    # A 4 cm thick wall halfway between c0 and c6 (two rows apart along x), from the table
    # up to 0.25 m, across the path.
    mid = 0.5 * (xa + xb)
    world.add_obstacle("wall", *box((0.04, 0.3, 0.25), (mid[0], mid[1], 0.125)))
    result = check_line(world, qa, qb)
    assert not result.free and result.contact.b == "wall"
    assert 0.2 < result.s < 0.8
    # The same wall far away does not block it.
    world.remove_obstacle("wall")
    world.add_obstacle("far wall", *box((0.04, 0.3, 0.25), (mid[0], mid[1] + 1.0, 0.125)))
    assert check_line(world, qa, qb).free


def test_checked_samples_are_at_most_5mm_apart_for_the_tool(panda):
    robot, world, _planner, at = panda
    qa, qb = at["home"][1], at["c8"][1]
    result = check_line(world, qa, qb)
    path_length = np.sum(np.linalg.norm(np.diff(robot.tool_positions(
        qa + np.linspace(0, 1, 2001)[:, None] * (qb - qa)), axis=0), axis=1))
    assert result.free
    assert result.checks >= path_length / 0.005  # at least one check per 5 mm of tool path


def test_blocked_move_goes_through_via_poses(panda):
    robot, world, planner, at = panda
    (xa, qa), (xb, qb) = at["c0"], at["c6"]
    mid = 0.5 * (xa + xb)
    world.add_obstacle("low wall", *box((0.04, 0.3, 0.17), (mid[0], mid[1], 0.085)))
    steps = planner.transfer("move c0->c6", qa, qb, xa, xb)
    assert [s.label for s in steps] == ["lift", "transfer", "descend"]
    for s in steps:
        assert check_line(world, s.q0, s.q1).free
    lift_top = robot.tool_pose(steps[0].q1).translation
    assert lift_top[2] == pytest.approx(xa[2] + 0.10, abs=1e-3)  # the first via height works


def test_wall_too_high_for_every_via_raises(panda):
    _robot, world, planner, at = panda
    (xa, qa), (xb, qb) = at["c0"], at["c6"]
    mid = 0.5 * (xa + xb)
    world.add_obstacle("tall wall", *box((0.04, 1.0, 1.2), (mid[0], mid[1], 0.6)))
    with pytest.raises(CollisionError, match=r"move c0->c6: panda_\w+ collides with tall wall and no via pose .* tried via heights \[0\.1, 0\.2, 0\.3\] m"):
        planner.transfer("move c0->c6", qa, qb, xa, xb)


def test_wipe_touches_only_its_own_part(panda):
    _robot, world, planner, at = panda
    steps = planner.clean_steps(4, at["c4"][1])
    wipe_qs = [s.q1 for s in steps if s.label == "wipe"]
    # Wiping reaches down onto the part: without the exemption its own part is hit ...
    contacts = [world.collision(q) for q in wipe_qs]
    assert any(c is not None and c.b == "part c4" for c in contacts)
    assert all(c is None or c.b == "part c4" for c in contacts)
    # ... and with it nothing else is.
    assert all(world.collision(q, exempt=frozenset({"part c4"})) is None for q in wipe_qs)


def coal_self_collision(robot: Robot, world: CollisionWorld, q: np.ndarray) -> bool:
    """Pinocchio's coal engine on the original URDF shapes, over the same link pairs."""
    model = robot.collision_model.copy()
    allowed = {frozenset((a.link, b.link)) for a, b in world.self_pairs}
    objects = model.geometryObjects
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            li = robot.model.frames[objects[i].parentFrame].name
            lj = robot.model.frames[objects[j].parentFrame].name
            if frozenset((li, lj)) in allowed:
                model.addCollisionPair(pin.CollisionPair(i, j))
    data = pin.GeometryData(model)
    return bool(pin.computeCollisions(robot.model, robot.data, model, data, q, True))


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_self_collision_agrees_with_coal(cell):
    robot = robot_for(cell, 2, 2)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(11)
    lo, hi = robot.limits.lower, robot.limits.upper
    hits = 0
    for _ in range(150):
        q = lo + (hi - lo) * rng.uniform(size=robot.dof)
        world.place(q)
        ours = any(
            fcl.collide(a.obj, b.obj, fcl.CollisionRequest(), fcl.CollisionResult())
            for a, b in world.self_pairs
        )
        assert ours == coal_self_collision(robot, world, q), q
        hits += ours
    assert 0 < hits < 150  # the sample covers both verdicts


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_distance_to_an_obstacle_agrees_with_coal(cell):
    robot = robot_for(cell, 2, 2)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = robot.home + rng.normal(0, 0.3, robot.dof)
        q = np.clip(q, robot.limits.lower, robot.limits.upper)
        center = np.array([0.5, 0.0, 0.3]) + rng.uniform(-0.2, 0.2, 3)
        ball = fcl.CollisionObject(fcl.Sphere(0.05), fcl.Transform(center))
        ours, _ = world.distance_to(q, ball)
        # Independent: coal's distances from the original URDF shapes to the same sphere.
        model = robot.collision_model.copy()
        ball_id = model.addGeometryObject(
            pin.GeometryObject("ball", 0, pin.SE3(np.eye(3), center), coal.Sphere(0.05))
        )
        for i in range(ball_id):
            if robot.collision_model.geometryObjects[i].parentJoint != 0:
                model.addCollisionPair(pin.CollisionPair(i, ball_id))
        data = pin.GeometryData(model)
        pin.computeDistances(robot.model, robot.data, model, data, q)
        theirs = min(r.min_distance for r in data.distanceResults)
        if theirs > 0:
            assert ours == pytest.approx(theirs, abs=2e-4)
        else:
            assert ours <= 1e-6


def test_min_distance_to_fixtures_is_positive_when_free(panda):
    _robot, world, _planner, at = panda
    q = at["c4"][1]
    d, link, fixture = world.min_distance(q)
    assert world.collision(q) is None and d > 0
    assert fixture.startswith("part") and "finger" in link  # the fingertips are lowest


@pytest.mark.parametrize(
    ("pack", "message"),
    [
        # Under the robot: the bin stands where the base is.
        ({"position": [0.0, 0.0, 0.9], "bin_size": [0.1, 0.1, 0.1]},
         r"the robot base \(panda_link0\) overlaps the pack bin: move pack\.position or make pack\.bin_size smaller"),
        # Tall enough to reach the hand at home.
        ({"position": [0.3, 0.0, 0.7], "bin_size": [0.2, 0.2, 0.55]},
         r"the robot at robot\.home \(panda_\w+\) overlaps the pack bin: move pack\.position or make pack\.bin_size smaller"),
    ],
)
def test_a_bin_in_the_robot_is_blamed_on_the_pack_fields(pack, message):
    spec = load_cell("panda")
    data = spec.to_dict()
    data["pack"].update(pack)
    bad = CellSpec.from_dict(data, source="cell.toml")
    with pytest.raises(CellSpecError, match=message) as caught:
        CollisionWorld(Robot(bad))
    assert caught.value.field == "pack.position"
