"""MotionModel: the trajectory and duration of every action of a cell, cached on disk.

For a cell file and grid it holds ``moveTo(c)`` from every location to every cell, and
``assemble``, failed ``assemble`` and ``clean`` at every cell. Building it runs IK, Ruckig and
swept FCL checks for all of them; the result is cached under a key made of the cell's values,
the grid, lvibra's version and the versions of the libraries that compute it, so a second run
loads it in milliseconds and any change rebuilds it.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from lvibra.cell.grid import HOME, PACK, Grid
from lvibra.cell.spec import CellSpec
from lvibra.errors import CacheError, LvibraError
from lvibra.motion.ruckig_adapter import RuckigLimits
from lvibra.motion.stats import BuildStats
from lvibra.motion.trajectory import Primitive, Step, Trajectory, sample_primitives

ACTIONS = ("move", "assemble", "assemble_fail", "clean")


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
    """moves[i][j]: moveTo(c{j}) from locations[i]."""
    assembles: tuple[Primitive, ...] = field(repr=False)
    assemble_fails: tuple[Primitive, ...] = field(repr=False)
    cleans: tuple[Primitive, ...] = field(repr=False)
    key: str = ""
    """Cache key this model was built or loaded under."""
    stats: BuildStats | None = field(default=None, compare=False, repr=False)
    """BuildStats of the build, or None when loaded from the cache."""

    @property
    def n_cells(self) -> int:
        """Number of grid cells N."""
        return self.rows * self.cols

    @property
    def cell_names(self) -> tuple[str, ...]:
        """``("c0", ..., "c{N-1}")``."""
        return self.locations[1:-1]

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
        index = self.location_index(name) - 1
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

    def trajectory(self, primitives: list[Primitive]) -> Trajectory:
        """Sample primitives that follow one another into one trajectory."""
        return sample_primitives(primitives, self.limits, self.period, self.joint_names)

    def tour(self) -> list[Primitive]:
        """Every distinct primitive once, joined into one continuous motion from home.

        Where the next primitive starts elsewhere than the last one ended, a connecting motion
        (action ``"connect"``) is inserted: the model's own moveTo for a cell, or the reverse of
        home -> cell to go home. Each is a checked path, so the whole tour is collision-free
        and within limits end to end.
        """
        n = self.n_cells
        order = list(self.moves[0])
        for i in range(n):
            order += [p for p in self.moves[1 + i] if p.start != p.end]
            order += [self.cleans[i], self.assemble_fails[i]]
        for i in range(n):
            order += [self.assembles[i], self.moves[-1][(i + 1) % n]]
        out: list[Primitive] = []
        here = HOME
        for primitive in order:
            if here != primitive.start:
                if primitive.start == HOME:
                    out.append(_connect(_reversed(self.move(HOME, here))))
                else:
                    out.append(_connect(self.move(here, primitive.start)))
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


def _reversed(primitive: Primitive) -> Primitive:
    """``primitive`` run backwards."""
    steps = tuple(s.reversed() for s in reversed(primitive.steps))
    return Primitive(primitive.action, primitive.end, primitive.start, primitive.start, steps)


def _connect(primitive: Primitive) -> Primitive:
    """``primitive`` relabelled as a connecting motion of a tour."""
    return Primitive("connect", primitive.start, primitive.end, primitive.cell, primitive.steps)


# --- building -----------------------------------------------------------------------------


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
    key = cache_key(spec)
    path = cache_path(spec, key, cache_dir)
    if cache and path.is_file():
        try:
            return load_model(path, key)
        except CacheError:
            pass  # damaged or stale: rebuild and replace it
    model = _build(spec, key)
    if cache:
        save_model(model, path)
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
    grid = Grid.from_spec(spec)
    n = grid.n_cells
    cells = grid.cell_names
    L = len(names)

    # moves[i][j]; a move and its reverse share one swept check (the same joint line).
    transfers: dict[tuple[int, int], tuple[Step, ...]] = {}
    moves: list[list[Primitive]] = []
    for i in range(L):
        row = []
        for j in range(n):
            target = 1 + j
            what = f"move {names[i]}->{cells[j]}"
            if i == target:
                steps: tuple[Step, ...] = (Step("move", qs[i], qs[i], 0.0),)
            elif (target, i) in transfers:
                steps = planner.reverse(transfers[(target, i)], what)
            else:
                steps = planner.transfer(what, qs[i], qs[target], xyz[i], xyz[target])
            transfers[(i, target)] = steps
            row.append(Primitive("move", names[i], cells[j], cells[j], steps))
        moves.append(row)

    place = planner.place_steps(qs[-1])
    assembles, fails, cleans = [], [], []
    for j in range(n):
        q_a = qs[1 + j]
        _, attempt = planner.assemble_steps(j, q_a)
        carry = tuple(
            Step("carry" if s.label == "move" else f"carry {s.label}", s.q0, s.q1, s.duration)
            for s in planner.reverse(transfers[(L - 1, 1 + j)], f"assemble {cells[j]}")
        )
        assembles.append(Primitive("assemble", cells[j], PACK, cells[j], attempt + carry + place))
        fails.append(Primitive("assemble_fail", cells[j], cells[j], cells[j], attempt))
        cleans.append(Primitive("clean", cells[j], cells[j], cells[j], planner.clean_steps(j, q_a)))

    planner.stats.total_s = time.perf_counter() - t_start
    return MotionModel(
        cell=spec.name,
        robot_urdf=spec.robot.urdf,
        tool_frame=spec.robot.tool_frame,
        base_pose=spec.robot.base_pose,
        rows=grid.rows,
        cols=grid.cols,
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


# --- cache --------------------------------------------------------------------------------

_LIBRARIES = ("pin", "ruckig", "python-fcl", "example-robot-data", "numpy")
CACHE_FORMAT = 1


def _code_fingerprint() -> str:
    """SHA-256 of the sources that compute a motion model, so a changed lvibra rebuilds."""
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for folder in ("cell", "kinematics", "motion", "collision"):
        for source in sorted((root / folder).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


def cache_key(spec: CellSpec) -> str:
    """SHA-256 over the cell's values (grid included), lvibra's version and sources, and the
    versions of the libraries that compute the model."""
    from lvibra import __version__

    versions = {}
    for name in _LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "?"
    text = json.dumps(
        {"cell": spec.digest(), "lvibra": __version__, "code": _code_fingerprint(), "libs": versions,
         "format": CACHE_FORMAT},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def default_cache_dir() -> Path:
    """``$LVIBRA_CACHE_DIR``, else ``$XDG_CACHE_HOME/lvibra``, else ``~/.cache/lvibra``."""
    if os.environ.get("LVIBRA_CACHE_DIR"):
        return Path(os.environ["LVIBRA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "lvibra"


def cache_path(spec: CellSpec, key: str, cache_dir: Path | None = None) -> Path:
    """Where the model of ``spec`` under ``key`` is cached."""
    directory = cache_dir or default_cache_dir()
    return directory / f"{spec.name}-{spec.grid.rows}x{spec.grid.cols}-{key[:16]}.npz"


def save_model(model: MotionModel, path: Path) -> None:
    """Write ``model`` to ``path`` atomically; older entries of the same cell and grid go."""
    from lvibra.export import atomic_write_bytes

    primitives = model.primitives() + [p for row in model.moves for p in row if p.start == p.end]
    steps = [s for p in primitives for s in p.steps]
    index = []
    first = 0
    for p in primitives:
        index.append([p.action, p.start, p.end, p.cell, first, len(p.steps)])
        first += len(p.steps)
    meta = {
        "format": CACHE_FORMAT,
        "key": model.key,
        "cell": model.cell,
        "robot_urdf": model.robot_urdf,
        "tool_frame": model.tool_frame,
        "base_pose": list(model.base_pose),
        "rows": model.rows,
        "cols": model.cols,
        "joint_names": list(model.joint_names),
        "period": model.period,
        "locations": list(model.locations),
        "primitives": index,
        "step_labels": [s.label for s in steps],
    }
    import io

    buffer = io.BytesIO()
    np.savez(
        buffer,
        meta=np.array(json.dumps(meta)),
        velocity=model.limits.velocity,
        acceleration=model.limits.acceleration,
        jerk=model.limits.jerk,
        lower=model.position_limits[0],
        upper=model.position_limits[1],
        location_xyz=model.location_xyz,
        location_q=model.location_q,
        step_q0=np.array([s.q0 for s in steps]),
        step_q1=np.array([s.q1 for s in steps]),
        step_duration=np.array([s.duration for s in steps]),
        step_dwell=np.array([s.dwell for s in steps]),
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buffer.getvalue())
    stem = path.name.rsplit("-", 1)[0]
    for old in path.parent.glob(f"{stem}-*.npz"):
        if old != path:
            old.unlink(missing_ok=True)


def load_model(path: Path, key: str | None = None) -> MotionModel:
    """Read a cached model; raises CacheError when it is damaged or (with ``key``) stale."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["meta"]))
        if meta.get("format") != CACHE_FORMAT or (key is not None and meta["key"] != key):
            raise CacheError(f"{path}: cache entry is stale")
        labels = meta["step_labels"]
        q0, q1 = arrays["step_q0"], arrays["step_q1"]
        duration, dwell = arrays["step_duration"], arrays["step_dwell"]
        steps = [
            Step(labels[k], q0[k], q1[k], float(duration[k]), bool(dwell[k]))
            for k in range(len(labels))
        ]
        by_kind: dict[str, list[Primitive]] = {a: [] for a in ACTIONS}
        for action, start, end, cell, first, count in meta["primitives"]:
            by_kind[action].append(Primitive(action, start, end, cell, tuple(steps[first : first + count])))
        locations = tuple(meta["locations"])
        cells = locations[1:-1]
        moves_by = {(p.start, p.cell): p for p in by_kind["move"]}
        moves = tuple(tuple(moves_by[(loc, c)] for c in cells) for loc in locations)
        return MotionModel(
            cell=meta["cell"],
            robot_urdf=meta["robot_urdf"],
            tool_frame=meta["tool_frame"],
            base_pose=tuple(meta["base_pose"]),
            rows=meta["rows"],
            cols=meta["cols"],
            joint_names=tuple(meta["joint_names"]),
            limits=RuckigLimits(arrays["velocity"], arrays["acceleration"], arrays["jerk"]),
            position_limits=(arrays["lower"], arrays["upper"]),
            period=meta["period"],
            locations=locations,
            location_xyz=arrays["location_xyz"],
            location_q=arrays["location_q"],
            moves=moves,
            assembles=tuple(by_kind["assemble"]),
            assemble_fails=tuple(by_kind["assemble_fail"]),
            cleans=tuple(by_kind["clean"]),
            key=meta["key"],
        )
    except CacheError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise CacheError(f"{path}: damaged cache entry ({exc})") from None
