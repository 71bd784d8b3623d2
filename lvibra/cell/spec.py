"""CellSpec: the validated content of a cell file (``robots/*.toml``).

A cell file describes one robot working over one table: which URDF, which tool frame, where the
robot and the table stand, the grid of cells on the table, the motion parameters of the three
actions, the pack station and the speed-and-separation-monitoring parameters. Every field is
checked when the file is read (:mod:`lvibra.cell.schema`); a bad one raises
:class:`~lvibra.errors.CellSpecError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lvibra.cell.schema import GRID_SIZE, SCHEMA, parse_sections
from lvibra.cell.schema import count as _count
from lvibra.cell.sections import (
    CleanSpec,
    GridSpec,
    HumansSpec,
    LimitsSpec,
    MotionSpec,
    PackSpec,
    RobotSpec,
    SafetySpec,
    TableSpec,
    body_table,
)
from lvibra.errors import CellSpecError, ParameterError


def _grid_size(name: str, value: Any) -> int:
    try:
        return _count(*GRID_SIZE)(name, value)
    except CellSpecError:
        raise ParameterError(name, f"= {value!r} is invalid: expected an integer in [{GRID_SIZE[0]}, {GRID_SIZE[1]}]") from None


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
    other_bins: tuple[tuple[str, PackSpec], ...] = ()
    """The pack stations of the other arms sharing the table, (arm name, station): fixtures
    this arm's motions must avoid (empty for a single-arm cell; see :mod:`lvibra.cell.shared`)."""
    source: str = field(default="", compare=False)
    """The file it was read from ("" when built in code)."""

    def __post_init__(self) -> None:
        _check_ranges(self)
        _check_consistency(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> CellSpec:
        """Validate a parsed cell file. Raises CellSpecError naming the first bad field."""
        try:
            return cls(**parse_sections(data), source=source)
        except CellSpecError as exc:
            raise (exc.with_source(source) if source else exc) from None

    def with_grid(self, rows: int | None = None, cols: int | None = None) -> CellSpec:
        """The same cell with another grid size; ParameterError names ``rows`` or ``cols``."""
        grid = dataclasses.replace(
            self.grid,
            rows=self.grid.rows if rows is None else _grid_size("rows", rows),
            cols=self.grid.cols if cols is None else _grid_size("cols", cols),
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
        if not self.other_bins:  # a single-arm cell's data (and digest) is what it always was
            data.pop("other_bins")
        data["robot"]["locked_joints"] = dict(self.robot.locked_joints)
        data["safety"]["body"] = body_table(self.safety.body)
        drop_robot_defaults(data["robot"])
        return data

    def digest(self) -> str:
        """SHA-256 of the spec's canonical JSON without ``[safety]`` and ``[humans]``: changes
        whenever a value changes that motion models and policies depend on (separation
        monitoring and people only enter simulations)."""
        return motion_digest(self.to_dict())


def drop_robot_defaults(robot: dict[str, Any]) -> None:
    """Leave out the robot fields added since cells were first digested while they keep their
    default, so a cell that does not use them keeps its digest (and its policy files)."""
    if not robot["package_dirs"]:
        robot.pop("package_dirs")


def motion_digest(data: dict[str, Any]) -> str:
    """SHA-256 of a cell's plain data (``to_dict``) as canonical JSON, without ``[safety]``
    and ``[humans]``: what motion models and policies depend on."""
    data = {k: v for k, v in data.items() if k not in ("safety", "humans")}
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _check_ranges(spec: CellSpec) -> None:
    """Every field inside its range, however the spec was built: from a file (parsed already)
    or in code, e.g. with :func:`dataclasses.replace`, which no parser sees."""
    for section, (_, fields) in SCHEMA.items():
        values = getattr(spec, section)
        for key, (check, _) in fields.items():
            value = getattr(values, key)
            check(f"{section}.{key}", dict(value) if key == "locked_joints" else value)


def _check_consistency(spec: CellSpec) -> None:
    """Checks that span fields: lengths agree, the grid fits the table, heights are ordered."""
    _check_joint_counts(spec)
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


def _check_joint_counts(spec: CellSpec) -> None:
    """Blame a limits list whose length differs from robot.home's while another limits list
    agrees with robot.home: it is the odd one out. When none agrees, the file alone cannot
    tell whether robot.home or the limits are wrong; the URDF can, so
    :class:`~lvibra.kinematics.robot.Robot` checks robot.home first, then every limits list,
    against the URDF's joint count."""
    dof = len(spec.robot.home)
    lists = {
        "limits.acceleration": spec.limits.acceleration,
        "limits.jerk": spec.limits.jerk,
        "limits.velocity": spec.limits.velocity,
    }
    lists = {name: values for name, values in lists.items() if values}
    agree = [name for name, values in lists.items() if len(values) == dof]
    if not agree:
        return
    for name, values in lists.items():
        if len(values) != dof:
            raise CellSpecError(
                f"{name} has {len(values)} values but robot.home has {dof} joints; give one "
                "value per joint",
                field=name,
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


def names_shipped_cell(cell: str | Path) -> bool:
    """Whether ``cell`` is a shipped cell's name rather than a path: a string of letters,
    digits, ``_`` and ``-`` only (``"panda"``); anything else (``"./panda"``, ``"x.toml"``, a
    Path) is a path, so a file or folder in the working directory never shadows a shipped
    cell."""
    return isinstance(cell, str) and re.fullmatch(r"[A-Za-z0-9_-]+", cell) is not None


def cell_path(cell: str | Path) -> Path:
    """The cell file that ``cell`` names (a shipped cell's name or a path), checked to be a
    regular file; CellSpecError otherwise."""
    def shipped() -> str:  # listed only when a message needs it
        return f"shipped cells: {', '.join(available_cells())}, or give a path to a .toml file"

    if not isinstance(cell, str | Path):
        raise CellSpecError(f"a cell is a shipped cell's name or a path, not {type(cell).__name__}; {shipped()}")
    if not str(cell):
        raise CellSpecError(f"the cell name is empty; {shipped()}")
    by_name = names_shipped_cell(cell)
    path = robots_dir() / f"{cell}.toml" if by_name else Path(cell)
    try:
        if by_name and not path.is_file():
            raise CellSpecError(f"unknown cell {str(cell)[:80]!r}; {shipped()}")
        if path.is_dir():
            raise CellSpecError(f"cell file {str(path)!r} is a folder; give a .toml file in it")
        if not path.is_file():
            kind = "is not a regular file" if path.exists() else "does not exist"
            raise CellSpecError(f"cell file {str(path)!r} {kind}")
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        reason = getattr(exc, "strerror", None) or exc
        raise CellSpecError(f"cell {str(cell)[:80]!r} cannot be opened: {reason}") from None
    return path


def load_cell(
    cell: str | Path = DEFAULT_CELL, rows: int | None = None, cols: int | None = None
) -> CellSpec:
    """Read and validate a cell file.

    Args:
        cell: a shipped cell's name (``"panda"``, ``"ur5"``; see :func:`names_shipped_cell`) or
            a path to a TOML file.
        rows: the grid's rows, over the file's (``None`` keeps them).
        cols: the grid's columns, over the file's (``None`` keeps them).
    """
    path = cell_path(cell)
    data = read_cell_file(path)
    if "arms" in data:
        raise CellSpecError(
            f"{path}: lists several arms ([[arms]]); every lvibra command but sweep takes it (sweep takes "
            "single-arm cells so far); in code, lvibra.load_shared_cell reads it", field="arms")
    try:
        spec = CellSpec.from_dict(data, source=str(path))
    except (ValueError, RecursionError) as exc:
        raise unusable(path, exc) from None
    return spec.with_grid(rows, cols) if rows is not None or cols is not None else spec


def read_cell_file(path: Path) -> dict[str, Any]:
    """The parsed TOML of a cell file; CellSpecError when it cannot be read or parsed."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CellSpecError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CellSpecError(f"{path}: cannot be read: {exc}") from None
    except (ValueError, RecursionError) as exc:
        raise unusable(path, exc) from None


def unusable(path: Path, exc: ValueError | RecursionError) -> CellSpecError:
    """The error for a file Python itself cannot hold: an integer of over 4300 digits (a
    ValueError when read or shown), or values nested thousands deep."""
    what = "its values are nested thousands deep" if isinstance(exc, RecursionError) else \
        "it holds a number of thousands of digits"
    return CellSpecError(f"{path}: not a usable cell file: {what}")


def cell_reference(spec: Any) -> str:
    """What loads ``spec`` (a one- or several-arm cell) again: a shipped cell's name, or the
    absolute path of the file it was read from ("" when it was built in code)."""
    if not spec.source:
        return ""
    path = Path(spec.source).resolve()
    return spec.name if path == (robots_dir() / f"{spec.name}.toml").resolve() else str(path)
