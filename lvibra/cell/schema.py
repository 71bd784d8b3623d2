"""The cell-file schema: every field's checker, and the parsing of a TOML table into sections.

Each checker takes (dotted field name, raw TOML value) and returns the typed value or raises
:class:`~lvibra.errors.CellSpecError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import lvibra.cell.sections as sections
from lvibra.cell.sections import Vec
from lvibra.errors import CellSpecError

GRID_SIZE = (1, 8)
"""Fewest and most rows (and columns) of a grid."""


def fail(name: str, value: Any, expected: str) -> CellSpecError:
    return CellSpecError(f"{name} = {value!r} is invalid: expected {expected}", field=name)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(name, value, "a finite number")
    return float(value)


def _positive(unit: str) -> Callable[[str, Any], float]:
    def check(name: str, value: Any) -> float:
        v = _number(name, value)
        if v <= 0:
            raise fail(name, value, f"a number > 0 [{unit}]")
        return v

    return check


def _probability(name: str, value: Any) -> float:
    v = _number(name, value)
    if not 0.0 <= v <= 1.0:
        raise fail(name, value, "a probability in [0, 1]")
    return v


def _nonnegative(unit: str) -> Callable[[str, Any], float]:
    def check(name: str, value: Any) -> float:
        v = _number(name, value)
        if v < 0:
            raise fail(name, value, f"a number >= 0 [{unit}]")
        return v

    return check


def _any_number(name: str, value: Any) -> float:
    return _number(name, value)


def count(lo: int, hi: int) -> Callable[[str, Any], int]:
    def check(name: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise fail(name, value, f"an integer in [{lo}, {hi}]")
        return int(value)

    return check


def _string(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise fail(name, value, "a non-empty string")
    return value


def _optional_string(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise fail(name, value, "a string (empty for none)")
    return value


def _vector(length: int | None, element: Callable[[str, Any], float], what: str) -> Callable:
    def check(name: str, value: Any) -> Vec:
        n = f"{length} " if length else ""
        if not isinstance(value, list) or (length is not None and len(value) != length):
            raise fail(name, value, f"a list of {n}{what}")
        if length is None and not value:
            raise fail(name, value, f"a non-empty list of {what}")
        return tuple(element(f"{name}[{i}]", v) for i, v in enumerate(value))

    return check


def _joint_map(name: str, value: Any) -> tuple[tuple[str, float], ...]:
    if not isinstance(value, dict):
        raise fail(name, value, "a table of joint name = position [rad or m]")
    return tuple(sorted((str(k), _number(f"{name}.{k}", v)) for k, v in value.items()))


# Each section: field -> (checker, required). The order is the order errors are found in.
SCHEMA: dict[str, tuple[type, dict[str, tuple[Callable[[str, Any], Any], bool]]]] = {
    "robot": (
        sections.RobotSpec,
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
        sections.LimitsSpec,
        {
            "velocity": (_vector(None, _positive("rad/s"), "numbers > 0 [rad/s]"), False),
            "acceleration": (_vector(None, _positive("rad/s^2"), "numbers > 0 [rad/s^2]"), True),
            "jerk": (_vector(None, _positive("rad/s^3"), "numbers > 0 [rad/s^3]"), True),
        },
    ),
    "table": (
        sections.TableSpec,
        {
            "center": (_vector(2, _any_number, "numbers [m]"), True),
            "size": (_vector(2, _positive("m"), "numbers > 0 [m]"), True),
            "height": (_any_number, True),
            "thickness": (_positive("m"), False),
        },
    ),
    "grid": (
        sections.GridSpec,
        {
            "rows": (count(*GRID_SIZE), True),
            "cols": (count(*GRID_SIZE), True),
            "pitch": (_positive("m"), True),
            "center": (_vector(2, _any_number, "numbers [m]"), True),
            "part_size": (_vector(3, _positive("m"), "numbers > 0 [m]"), False),
        },
    ),
    "motion": (
        sections.MotionSpec,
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
        sections.PackSpec,
        {
            "position": (_vector(3, _any_number, "numbers [m]"), True),
            "place_depth": (_nonnegative("m"), True),
            "release_dwell": (_nonnegative("s"), True),
            "bin_size": (_vector(3, _positive("m"), "numbers > 0 [m]"), False),
        },
    ),
    "clean": (
        sections.CleanSpec,
        {
            "wipe_height": (_nonnegative("m"), True),
            "amplitude": (_positive("m"), True),
            "strokes": (count(1, 20), True),
        },
    ),
    "safety": (
        sections.SafetySpec,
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
        sections.HumansSpec,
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


def parse_sections(data: Mapping[str, Any]) -> dict[str, Any]:
    """The top-level ``name`` and every section of a parsed cell file as typed values, each
    field checked in :data:`SCHEMA` order; CellSpecError names the first bad one."""
    if not isinstance(data, Mapping):
        raise CellSpecError(f"a cell file is a TOML table, got {type(data).__name__}")
    allowed = ["name", *SCHEMA]
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise CellSpecError(
            f"unknown key {unknown[0]!r} at the top level; allowed: {', '.join(allowed)}",
            field=unknown[0],
        )
    kwargs: dict[str, Any] = {"name": _string("name", data.get("name", ""))}
    for section, (section_cls, fields) in SCHEMA.items():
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
    return kwargs
