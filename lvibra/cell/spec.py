"""CellSpec: the validated content of a cell file (``robots/*.toml``).

A cell file describes one robot working over one table: which URDF, which tool frame, where the
robot and the table stand, the grid of cells on the table, the motion parameters of the three
actions, the pack station and the speed-and-separation-monitoring parameters. Every field is
checked when the file is read; a bad one raises :class:`~lvibra.errors.CellSpecError` naming the
field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lvibra.errors import CellSpecError

Vec = tuple[float, ...]


# --- field checkers -------------------------------------------------------------------------
# Each takes (dotted field name, raw TOML value) and returns the typed value or raises.


def _fail(name: str, value: Any, expected: str) -> CellSpecError:
    return CellSpecError(f"{name} = {value!r} is invalid: expected {expected}", field=name)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(name, value, "a finite number")
    return float(value)


def _positive(unit: str) -> Callable[[str, Any], float]:
    def check(name: str, value: Any) -> float:
        v = _number(name, value)
        if v <= 0:
            raise _fail(name, value, f"a number > 0 [{unit}]")
        return v

    return check


def _probability(name: str, value: Any) -> float:
    v = _number(name, value)
    if not 0.0 <= v <= 1.0:
        raise _fail(name, value, "a probability in [0, 1]")
    return v


def _nonnegative(unit: str) -> Callable[[str, Any], float]:
    def check(name: str, value: Any) -> float:
        v = _number(name, value)
        if v < 0:
            raise _fail(name, value, f"a number >= 0 [{unit}]")
        return v

    return check


def _any_number(name: str, value: Any) -> float:
    return _number(name, value)


def _count(lo: int, hi: int) -> Callable[[str, Any], int]:
    def check(name: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise _fail(name, value, f"an integer in [{lo}, {hi}]")
        return int(value)

    return check


def _string(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise _fail(name, value, "a non-empty string")
    return value


def _optional_string(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _fail(name, value, "a string (empty for none)")
    return value


def _vector(length: int | None, element: Callable[[str, Any], float], what: str) -> Callable:
    def check(name: str, value: Any) -> Vec:
        n = f"{length} " if length else ""
        if not isinstance(value, list) or (length is not None and len(value) != length):
            raise _fail(name, value, f"a list of {n}{what}")
        if length is None and not value:
            raise _fail(name, value, f"a non-empty list of {what}")
        return tuple(element(f"{name}[{i}]", v) for i, v in enumerate(value))

    return check


def _joint_map(name: str, value: Any) -> tuple[tuple[str, float], ...]:
    if not isinstance(value, dict):
        raise _fail(name, value, "a table of joint name = position [rad or m]")
    return tuple(sorted((str(k), _number(f"{name}.{k}", v)) for k, v in value.items()))


# --- the spec -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotSpec:
    """Which robot and how it is mounted."""

    urdf: str
    """URDF path inside example-robot-data's ``robots/`` folder."""
    tool_frame: str
    """Frame whose pose the actions place (the tool centre point)."""
    base_pose: Vec
    """Robot base in the world: x, y, z [m], roll, pitch, yaw [rad]."""
    home: Vec
    """Home joint configuration [rad]; every task starts here."""
    srdf: str = ""
    """SRDF path inside ``robots/`` whose disabled collision pairs are honoured ("" for none)."""
    locked_joints: tuple[tuple[str, float], ...] = ()
    """Joints held fixed (e.g. the gripper fingers) and their positions [rad or m]."""


@dataclass(frozen=True)
class LimitsSpec:
    """Joint limits beyond the URDF's positions."""

    acceleration: Vec
    """Maximum joint acceleration per joint [rad/s^2]."""
    jerk: Vec
    """Maximum joint jerk per joint [rad/s^3]."""
    velocity: Vec = ()
    """Maximum joint velocity per joint [rad/s]; empty means the URDF's velocity limits."""


@dataclass(frozen=True)
class TableSpec:
    """The work table: a box whose top face is the plane the grid lies on."""

    center: Vec
    """Centre of the top face, x, y [m] in the world."""
    size: Vec
    """Extent along x and y [m]."""
    height: float
    """z of the top face [m]."""
    thickness: float = 0.04
    """Thickness of the table board [m]."""


@dataclass(frozen=True)
class GridSpec:
    """The grid of cells on the table. Rows run along world x, columns along world y."""

    rows: int
    """Number of rows (along +x)."""
    cols: int
    """Number of columns (along +y)."""
    pitch: float
    """Distance between neighbouring cell centres [m]."""
    center: Vec
    """Centre of the grid, x, y [m] in the world."""
    part_size: Vec = (0.05, 0.05, 0.03)
    """Size of the part (or trash) on a cell, x, y, z [m], used for collision checks."""


@dataclass(frozen=True)
class MotionSpec:
    """Heights, dwells and sampling of the motion primitives."""

    approach_height: float
    """Tool height above the table top at a cell's approach pose [m]."""
    grasp_height: float
    """Tool height above the table top when grasping [m]."""
    grasp_dwell: float
    """Time the gripper needs to close on a part [s]."""
    tool_yaw: float = 0.0
    """Rotation of the tool about the world z axis at every pose [rad]; the tool points down."""
    via_heights: Vec = (0.10, 0.20, 0.30)
    """Lift heights tried, in order, when a straight joint move collides [m]."""
    period: float = 0.001
    """Sampling period of trajectories [s]; Ruckig rounds durations up to a multiple of it."""


@dataclass(frozen=True)
class PackSpec:
    """The pack station: where assembled parts are placed."""

    position: Vec
    """Tool position at the pack pose, x, y, z [m] in the world."""
    place_depth: float
    """How far the tool descends from the pack pose to place the part [m]."""
    release_dwell: float
    """Time the gripper needs to open [s]."""
    bin_size: Vec = (0.20, 0.20, 0.10)
    """Size of the pack bin, x, y, z [m]; it stands on the floor plane z = table height."""


@dataclass(frozen=True)
class CleanSpec:
    """The wipe that cleans a cell."""

    wipe_height: float
    """Tool height above the table top while wiping [m]."""
    amplitude: float
    """Half-length of one wipe stroke along world y [m]."""
    strokes: int
    """Number of back-and-forth strokes."""


@dataclass(frozen=True)
class SafetySpec:
    """Speed-and-separation monitoring parameters (ISO/TS 15066, clause 5.5.4)."""

    human_speed: float
    """v_h, speed of the human towards the robot [m/s] (ISO 13855: 1.6 m/s)."""
    reaction_time: float
    """T_r, time for the robot system to react to the human [s]."""
    stopping_time: float
    """T_s, time for the robot to stop [s]."""
    intrusion_distance: float
    """C, distance a body part can intrude before it is detected [m]."""
    human_position_uncertainty: float
    """Z_d, position uncertainty of the human sensing [m]."""
    robot_position_uncertainty: float
    """Z_r, position uncertainty of the robot [m]."""
    control_tick: float = 0.01
    """Period at which the collision-avoidance agent checks the separation [s]."""


@dataclass(frozen=True)
class HumansSpec:
    """People who step up to the table, reach into a cell, change what lies there and leave."""

    rate_per_min: float = 0.0
    """Mean arrivals per minute (a Poisson process; one person at a time)."""
    approach_distance: float = 2.0
    """How far beyond the table edge a person starts and ends their walk [m]."""
    dwell: float = 1.0
    """Time the hand stays at the cell [s]."""
    place_P: float = 0.4
    """Probability that the person puts down a piece."""
    place_T: float = 0.3
    """... trash."""
    place_PT: float = 0.1
    """... a piece with trash on it."""
    remove: float = 0.2
    """... takes away whatever lies on the cell."""

    @property
    def deeds(self) -> dict[str, float]:
        """What a person may do at a cell -> its probability."""
        return {"P": self.place_P, "T": self.place_T, "PT": self.place_PT, "remove": self.remove}


@dataclass(frozen=True)
class CellSpec:
    """A validated cell file. Build it with :func:`load_cell` or :meth:`from_dict`."""

    name: str
    robot: RobotSpec
    limits: LimitsSpec
    table: TableSpec
    grid: GridSpec
    motion: MotionSpec
    pack: PackSpec
    clean: CleanSpec
    safety: SafetySpec
    humans: HumansSpec = field(default_factory=HumansSpec)
    source: str = field(default="", compare=False)
    """The file it was read from ("" when built in code)."""

    def __post_init__(self) -> None:
        _check_consistency(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> CellSpec:
        """Validate a parsed cell file. Raises CellSpecError naming the first bad field."""
        try:
            return _build(cls, data, source)
        except CellSpecError as exc:
            raise (exc.with_source(source) if source else exc) from None

    def with_grid(self, rows: int | None = None, cols: int | None = None) -> CellSpec:
        """The same cell with another grid size (the ``--rows/--cols`` overrides)."""
        grid = dataclasses.replace(
            self.grid,
            rows=self.grid.rows if rows is None else _count(1, 8)("--rows", rows),
            cols=self.grid.cols if cols is None else _count(1, 8)("--cols", cols),
        )
        return dataclasses.replace(self, grid=grid)

    @property
    def n_cells(self) -> int:
        """Number of cells on the grid."""
        return self.grid.rows * self.grid.cols

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain data (what a cell file would hold), without ``source``."""
        data = dataclasses.asdict(self)
        data.pop("source")
        data["robot"]["locked_joints"] = dict(self.robot.locked_joints)
        return data

    def digest(self) -> str:
        """SHA-256 of the spec's canonical JSON without ``[safety]`` and ``[humans]``: changes
        whenever a value changes that motion models and policies depend on (separation
        monitoring and people only enter simulations)."""
        data = self.to_dict()
        data.pop("safety")
        data.pop("humans")
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


# Each section: field -> (checker, required). The order is the order errors are found in.
_SCHEMA: dict[str, tuple[type, dict[str, tuple[Callable[[str, Any], Any], bool]]]] = {
    "robot": (
        RobotSpec,
        {
            "urdf": (_string, True),
            "srdf": (_optional_string, False),
            "tool_frame": (_string, True),
            "base_pose": (_vector(6, _any_number, "numbers [m, m, m, rad, rad, rad]"), True),
            "home": (_vector(None, _any_number, "joint positions [rad]"), True),
            "locked_joints": (_joint_map, False),
        },
    ),
    "limits": (
        LimitsSpec,
        {
            "velocity": (_vector(None, _positive("rad/s"), "numbers > 0 [rad/s]"), False),
            "acceleration": (_vector(None, _positive("rad/s^2"), "numbers > 0 [rad/s^2]"), True),
            "jerk": (_vector(None, _positive("rad/s^3"), "numbers > 0 [rad/s^3]"), True),
        },
    ),
    "table": (
        TableSpec,
        {
            "center": (_vector(2, _any_number, "numbers [m]"), True),
            "size": (_vector(2, _positive("m"), "numbers > 0 [m]"), True),
            "height": (_any_number, True),
            "thickness": (_positive("m"), False),
        },
    ),
    "grid": (
        GridSpec,
        {
            "rows": (_count(1, 8), True),
            "cols": (_count(1, 8), True),
            "pitch": (_positive("m"), True),
            "center": (_vector(2, _any_number, "numbers [m]"), True),
            "part_size": (_vector(3, _positive("m"), "numbers > 0 [m]"), False),
        },
    ),
    "motion": (
        MotionSpec,
        {
            "approach_height": (_positive("m"), True),
            "grasp_height": (_nonnegative("m"), True),
            "grasp_dwell": (_nonnegative("s"), True),
            "tool_yaw": (_any_number, False),
            "via_heights": (_vector(None, _positive("m"), "numbers > 0 [m]"), False),
            "period": (_positive("s"), False),
        },
    ),
    "pack": (
        PackSpec,
        {
            "position": (_vector(3, _any_number, "numbers [m]"), True),
            "place_depth": (_nonnegative("m"), True),
            "release_dwell": (_nonnegative("s"), True),
            "bin_size": (_vector(3, _positive("m"), "numbers > 0 [m]"), False),
        },
    ),
    "clean": (
        CleanSpec,
        {
            "wipe_height": (_nonnegative("m"), True),
            "amplitude": (_positive("m"), True),
            "strokes": (_count(1, 20), True),
        },
    ),
    "safety": (
        SafetySpec,
        {
            "human_speed": (_positive("m/s"), True),
            "reaction_time": (_nonnegative("s"), True),
            "stopping_time": (_nonnegative("s"), True),
            "intrusion_distance": (_nonnegative("m"), True),
            "human_position_uncertainty": (_nonnegative("m"), True),
            "robot_position_uncertainty": (_nonnegative("m"), True),
            "control_tick": (_positive("s"), False),
        },
    ),
    "humans": (
        HumansSpec,
        {
            "rate_per_min": (_nonnegative("1/min"), False),
            "approach_distance": (_positive("m"), False),
            "dwell": (_nonnegative("s"), False),
            "place_P": (_probability, False),
            "place_T": (_probability, False),
            "place_PT": (_probability, False),
            "remove": (_probability, False),
        },
    ),
}
_OPTIONAL_SECTIONS = frozenset({"humans"})
"""Sections whose every field has a default; a cell file may leave them out."""


def _build(cls: type[CellSpec], data: Mapping[str, Any], source: str) -> CellSpec:
    if not isinstance(data, Mapping):
        raise CellSpecError(f"a cell file is a TOML table, got {type(data).__name__}")
    allowed = ["name", *_SCHEMA]
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise CellSpecError(
            f"unknown key {unknown[0]!r} at the top level; allowed: {', '.join(allowed)}",
            field=unknown[0],
        )
    kwargs: dict[str, Any] = {"name": _string("name", data.get("name", "")), "source": source}
    for section, (section_cls, fields) in _SCHEMA.items():
        raw = data.get(section)
        if raw is None and section in _OPTIONAL_SECTIONS:
            raw = {}
        if not isinstance(raw, Mapping):
            raise CellSpecError(f"missing section [{section}] (a TOML table)", field=section)
        unknown = [k for k in raw if k not in fields]
        if unknown:
            raise CellSpecError(
                f"unknown key {section}.{unknown[0]}; allowed in [{section}]: "
                f"{', '.join(fields)}",
                field=f"{section}.{unknown[0]}",
            )
        values = {}
        for key, (check, required) in fields.items():
            name = f"{section}.{key}"
            if key in raw:
                values[key] = check(name, raw[key])
            elif required:
                raise CellSpecError(f"missing required key {name}", field=name)
        kwargs[section] = section_cls(**values)
    return cls(**kwargs)


def _check_consistency(spec: CellSpec) -> None:
    """Checks that span fields: lengths agree, the grid fits the table, heights are ordered."""
    dof = len(spec.robot.home)
    for name, values in (
        ("limits.acceleration", spec.limits.acceleration),
        ("limits.jerk", spec.limits.jerk),
        ("limits.velocity", spec.limits.velocity),
    ):
        if values and len(values) != dof:
            raise CellSpecError(
                f"{name} has {len(values)} values but robot.home has {dof} joints; give one "
                "value per joint",
                field=name,
            )
    g, t = spec.grid, spec.table
    half_part = max(g.part_size[0], g.part_size[1]) / 2
    for axis, count, name in ((0, g.rows, "grid.rows"), (1, g.cols, "grid.cols")):
        extent = (count - 1) * g.pitch / 2 + half_part
        lo, hi = g.center[axis] - extent, g.center[axis] + extent
        t_lo, t_hi = t.center[axis] - t.size[axis] / 2, t.center[axis] + t.size[axis] / 2
        if lo < t_lo - 1e-9 or hi > t_hi + 1e-9:
            xy = "xy"[axis]
            raise CellSpecError(
                f"the grid does not fit the table: {name} = {count} at grid.pitch = {g.pitch} m "
                f"spans {xy} in [{lo:.3f}, {hi:.3f}] m but table spans [{t_lo:.3f}, {t_hi:.3f}] "
                f"m; use fewer {name.split('.')[1]}, a smaller pitch or a larger table.size",
                field=name,
            )
    if g.pitch < max(g.part_size[0], g.part_size[1]):
        raise CellSpecError(
            f"grid.pitch = {g.pitch} m is smaller than a part ({max(g.part_size[:2])} m): "
            "neighbouring parts would overlap",
            field="grid.pitch",
        )
    m = spec.motion
    if m.grasp_height >= m.approach_height:
        raise CellSpecError(
            f"motion.grasp_height = {m.grasp_height} m must be below motion.approach_height = "
            f"{m.approach_height} m",
            field="motion.grasp_height",
        )
    if spec.clean.wipe_height >= m.approach_height:
        raise CellSpecError(
            f"clean.wipe_height = {spec.clean.wipe_height} m must be below "
            f"motion.approach_height = {m.approach_height} m",
            field="clean.wipe_height",
        )
    if spec.clean.amplitude > g.pitch / 2:
        raise CellSpecError(
            f"clean.amplitude = {spec.clean.amplitude} m must be at most half of grid.pitch "
            f"({g.pitch / 2} m) so a wipe stays on its own cell",
            field="clean.amplitude",
        )
    p = spec.pack
    place_z = p.position[2] - p.place_depth
    bin_top = t.height + p.bin_size[2]
    if place_z <= bin_top:
        raise CellSpecError(
            f"pack.position z - pack.place_depth = {place_z:.3f} m must be above the bin top "
            f"({bin_top:.3f} m = table.height + pack.bin_size z)",
            field="pack.place_depth",
        )
    tick = spec.safety.control_tick
    if abs(tick / m.period - round(tick / m.period)) > 1e-6 or tick < m.period:
        raise CellSpecError(
            f"safety.control_tick = {tick} s must be a whole multiple of motion.period = "
            f"{m.period} s (default 0.01 s)",
            field="safety.control_tick",
        )
    if tick > spec.safety.reaction_time:
        raise CellSpecError(
            f"safety.control_tick = {tick} s is longer than safety.reaction_time = "
            f"{spec.safety.reaction_time} s: the collision agent could not react in time",
            field="safety.control_tick",
        )
    deeds = spec.humans.deeds
    if abs(sum(deeds.values()) - 1.0) > 1e-9:
        raise CellSpecError(
            "humans.place_P + place_T + place_PT + remove = "
            f"{sum(deeds.values()):g}; the probabilities must add up to 1",
            field="humans.remove",
        )
    if m.period > 0.1:
        raise CellSpecError(
            f"motion.period = {m.period} s is too coarse; use at most 0.1 s (default 0.001 s)",
            field="motion.period",
        )


def robots_dir() -> Path:
    """The folder of shipped cell files (inside the wheel, or the repository's ``robots/``)."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "robots", here.parent / "robots"):
        if candidate.is_dir():
            return candidate
    raise CellSpecError(f"no shipped cell files found in {here / 'robots'}")


def available_cells() -> list[str]:
    """Names of the shipped cell files, the default (``panda``) first."""
    names = sorted(p.stem for p in robots_dir().glob("*.toml"))
    return sorted(names, key=lambda n: n != DEFAULT_CELL)


DEFAULT_CELL = "panda"


def load_cell(
    cell: str | Path = DEFAULT_CELL, rows: int | None = None, cols: int | None = None
) -> CellSpec:
    """Read and validate a cell file.

    Args:
        cell: a shipped cell's name (``"panda"``, ``"ur5"``) or a path to a TOML file.
        rows, cols: grid overrides; ``None`` keeps the file's grid.
    """
    path = Path(cell)
    if path.suffix != ".toml" and not path.exists():
        path = robots_dir() / f"{cell}.toml"
        if not path.is_file():
            raise CellSpecError(
                f"unknown cell {str(cell)!r}; shipped cells: {', '.join(available_cells())}, "
                "or give a path to a .toml file"
            )
    if not path.is_file():
        raise CellSpecError(f"cell file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CellSpecError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CellSpecError(f"{path}: cannot be read: {exc}") from None
    spec = CellSpec.from_dict(data, source=str(path))
    return spec.with_grid(rows, cols) if rows is not None or cols is not None else spec
