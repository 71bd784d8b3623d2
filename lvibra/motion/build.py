"""Building a cell's motion model: IK of every location, then every primitive, timed with
Ruckig and swept with FCL; read from and written to the cache when it can be."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

from lvibra.cell.grid import Grid
from lvibra.cell.layout import PACK, ActionKind
from lvibra.cell.spec import CellSpec
from lvibra.errors import CacheError, CacheWarning, LvibraError, ParameterError
from lvibra.motion.cache import cache_key, cache_path, load_model, save_model
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive, Step, StepKind


def build_motion_model(spec: CellSpec, cache: bool = True, cache_dir: Path | None = None) -> MotionModel:
    """The motion model of ``spec``'s cell and grid, from the cache when it is there.

    Args:
        spec: the cell (with its grid).
        cache: read and write the on-disk cache.
        cache_dir: where the cache lives; default ``$LVIBRA_CACHE_DIR`` or
            ``~/.cache/lvibra``.

    Raises:
        UnreachablePoseError: a location's pose has no IK solution.
        CollisionError: a primitive collides and no via pose avoids it.
    """
    if not isinstance(spec, CellSpec):
        raise ParameterError("spec", f"must be a CellSpec (lvibra.load_cell(...)), not {type(spec).__name__}")
    key = cache_key(spec)
    path = cache_path(spec, key, cache_dir)
    try:
        cached = cache and path.is_file()
    except OSError as exc:  # a folder name the system refuses (too long)
        warnings.warn(f"cannot use the motion-model cache at {str(path.parent)[:80]!r} ({exc.strerror}); going on "
                      "without it", CacheWarning, stacklevel=2)
        cache = cached = False
    if cached:
        try:
            return load_model(path, key)
        except CacheError as exc:  # damaged or stale: rebuilt and replaced, never trusted
            warnings.warn(f"{exc}; rebuilding it", CacheWarning, stacklevel=2)
    model = _build(spec, key)
    if cache:
        try:
            save_model(model, path)
        except (OSError, LvibraError) as exc:  # a read-only folder, a file in the way, a full disk
            warnings.warn(f"cannot write the motion-model cache at {path} ({exc}); going on without it",
                          CacheWarning, stacklevel=2)
    return model


def _build(spec: CellSpec, key: str) -> MotionModel:
    # Imported here so that loading a cached model never pays for Pinocchio's URDF parsing.
    from lvibra.collision.world import CollisionWorld
    from lvibra.kinematics.robot import Robot
    from lvibra.motion.planner import MotionPlanner

    t_start = time.perf_counter()
    robot = Robot(spec)
    planner = MotionPlanner(robot, CollisionWorld(robot, spec), spec)
    names, xyz, qs = planner.solve_locations()
    layout = Grid.from_spec(spec).layout
    n = layout.n_cells
    cells = layout.cell_names
    L = len(names)
    pack = layout.pack_location

    # moves[i][j]; a move and its reverse share one swept check (the same joint line).
    transfers: dict[tuple[int, int], tuple[Step, ...]] = {}
    moves: list[list[Primitive]] = []
    for i in range(L):
        row = []
        for j in range(n):
            target = layout.location_of(j)
            what = f"move {names[i]}->{cells[j]}"
            if i == target:
                steps: tuple[Step, ...] = (Step(StepKind.MOVE, qs[i], qs[i], 0.0),)
            elif (target, i) in transfers:
                steps = planner.reverse(transfers[(target, i)], what)
            else:
                steps = planner.transfer(what, qs[i], qs[target], xyz[i], xyz[target])
            transfers[(i, target)] = steps
            row.append(Primitive(ActionKind.MOVE, names[i], cells[j], cells[j], steps))
        moves.append(row)

    place = planner.place_steps(qs[pack])
    assembles, fails, cleans = [], [], []
    for j in range(n):
        q_a = qs[layout.location_of(j)]
        _, attempt = planner.assemble_steps(j, q_a)
        carry = tuple(
            Step(s.label.carried, s.q0, s.q1, s.duration, segment=s.segment)
            for s in planner.reverse(transfers[(pack, layout.location_of(j))], f"assemble {cells[j]}")
        )
        assembles.append(Primitive(ActionKind.ASSEMBLE, cells[j], PACK, cells[j], attempt + carry + place))
        fails.append(Primitive(ActionKind.ASSEMBLE_FAIL, cells[j], cells[j], cells[j], attempt))
        cleans.append(Primitive(ActionKind.CLEAN, cells[j], cells[j], cells[j], planner.clean_steps(j, q_a)))

    planner.stats.total_s = time.perf_counter() - t_start
    return MotionModel(
        cell=spec.name,
        robot_urdf=spec.robot.urdf,
        tool_frame=spec.robot.tool_frame,
        base_pose=spec.robot.base_pose,
        rows=layout.rows,
        cols=layout.cols,
        joint_names=tuple(robot.joint_names),
        limits=planner.limits,
        position_limits=(robot.limits.lower, robot.limits.upper),
        period=spec.motion.period,
        locations=tuple(names),
        location_xyz=xyz,
        location_q=qs,
        moves=tuple(tuple(r) for r in moves),
        assembles=tuple(assembles),
        assemble_fails=tuple(fails),
        cleans=tuple(cleans),
        key=key,
        stats=planner.stats,
    )
