"""Motion-model build and reload times for the Panda cell on 2x2, 3x3 and 4x4 grids.

Prints, per grid: wall time of the build split into IK, Ruckig and swept collision checks with
the count of each call, and the reload time from the cache beside the build (the ratio is what
holds on a noisy machine). Then, as a peer for the collision share, one configuration's check
in lvibra's python-fcl world against Pinocchio's built-in coal engine on the same URDF shapes.

    python bench/motion_model.py
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from lvibra.cell.spec import load_cell
from lvibra.collision.world import CollisionWorld
from lvibra.kinematics.robot import Robot
from lvibra.motion.build import build_motion_model

AIM_BUILD_3X3_S = 2.0
AIM_RELOAD_MS = 50.0


def grid_row(size: int, cache_dir: Path) -> None:
    spec = load_cell("panda", size, size)
    model = build_motion_model(spec, cache_dir=cache_dir)
    s = model.stats
    reloads = []
    for _ in range(7):
        t0 = time.perf_counter()
        again = build_motion_model(spec, cache_dir=cache_dir)
        reloads.append(time.perf_counter() - t0)
        assert again.from_cache
    reload = statistics.median(reloads)
    other = s.total_s - s.ik_s - s.ruckig_s - s.collision_s
    print(
        f"{size}x{size}  locations {len(model.locations):3d}  primitives {len(model.primitives()):4d}  "
        f"build {s.total_s:6.3f} s  = IK {s.ik_s:6.3f} s ({s.ik_calls:4d} solves)"
        f" + Ruckig {s.ruckig_s:6.3f} s ({s.ruckig_calls:4d} segments)"
        f" + collision {s.collision_s:6.3f} s ({s.collision_checks:6d} configurations)"
        f" + other {other:5.3f} s   reload {reload * 1000:6.2f} ms (median of 7)"
        f"   build/reload {s.total_s / reload:7.0f}x"
    )
    if size == 3:
        print(
            f"      aim 3x3: build < {AIM_BUILD_3X3_S} s: {'met' if s.total_s < AIM_BUILD_3X3_S else 'MISSED'}, "
            f"reload < {AIM_RELOAD_MS} ms: {'met' if reload * 1000 < AIM_RELOAD_MS else 'MISSED'}"
        )


def collision_peer(samples: int = 2000) -> None:
    """Per-configuration self + fixture check: lvibra (python-fcl) vs coal inside Pinocchio."""
    robot = Robot(load_cell("panda", 3, 3))
    world = CollisionWorld(robot)
    rng = np.random.default_rng(0)
    qs = robot.home + rng.normal(0, 0.2, (samples, robot.dof))
    qs = np.clip(qs, robot.limits.lower, robot.limits.upper)

    t0 = time.perf_counter()
    for q in qs:
        world.collision(q)
    ours = (time.perf_counter() - t0) / samples

    # coal: the original URDF shapes, the same link pairs, plus the same fixture boxes.
    import coal

    model = robot.collision_model.copy()
    n_robot = len(model.geometryObjects)
    boxes = []
    for name, obj in world.environment.items():
        center = np.asarray(obj.getTranslation())
        side = np.asarray(world._env_geometry[name].side)
        boxes.append(model.addGeometryObject(
            pin.GeometryObject(name, 0, pin.SE3(np.eye(3), center), coal.Box(*side))
        ))
    allowed = {frozenset((a.link, b.link)) for a, b in world.self_pairs}
    objects = model.geometryObjects
    link = [robot.model.frames[objects[i].parentFrame].name for i in range(n_robot)]
    for i in range(n_robot):
        for j in range(i + 1, n_robot):
            if frozenset((link[i], link[j])) in allowed:
                model.addCollisionPair(pin.CollisionPair(i, j))
        if objects[i].parentJoint != 0:
            for b in boxes:
                model.addCollisionPair(pin.CollisionPair(i, b))
    data = pin.GeometryData(model)
    t0 = time.perf_counter()
    for q in qs:
        pin.computeCollisions(robot.model, robot.data, model, data, q, True)
    theirs = (time.perf_counter() - t0) / samples
    print(
        f"collision check of one configuration (Panda, {len(world.self_pairs)} self pairs, "
        f"{len(world.environment)} fixtures): lvibra/python-fcl {ours * 1e6:6.1f} us, "
        f"Pinocchio/coal computeCollisions {theirs * 1e6:6.1f} us (ratio {ours / theirs:4.1f}x)"
    )


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for size in (2, 3, 4):
            grid_row(size, Path(tmp))
    collision_peer()


if __name__ == "__main__":
    main()
