"""A sweep file and the sweep's flags read into a :class:`~lvibra.scale.sweep.SweepSpec`: the
``[sweep]`` table of a TOML file (:func:`load_sweep`) and the comma-separated lists the flags
take (``2x2,3x3``, ``0-4``, ``0.5,1``)."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lvibra.errors import LvibraError, ParameterError
from lvibra.scale.sweep import KEYS, MAX_RUNS, SweepSpec


def parse_sizes(text: str) -> tuple[tuple[int, int], ...]:
    """``"2x2,3x3"`` -> ((2, 2), (3, 3)); ParameterError naming ``sizes`` otherwise."""
    out = []
    for part in str(text).split(","):
        rows, sep, cols = part.strip().lower().partition("x")
        if not sep or not rows.isdigit() or not cols.isdigit():
            raise ParameterError("sizes", f"= {text!r}: each size is ROWSxCOLS, e.g. 2x2,3x3")
        out.append((int(rows), int(cols)))
    return tuple(out)


def parse_ints(text: str, name: str) -> tuple[int, ...]:
    """``"0,1,2"`` or ``"0-4"`` (or both: ``"0-2,7"``) -> the whole numbers; ParameterError
    naming ``name`` otherwise."""
    out: list[int] = []
    for part in str(text).split(","):
        first, dash, last = part.strip().partition("-")
        if not first.isdigit() or (dash and not last.isdigit()) or (dash and int(last) < int(first)):
            raise ParameterError(name, f"= {text!r}: give whole numbers >= 0 separated by commas, or a range "
                                 "FIRST-LAST, e.g. 0,1,2 or 0-4")
        if int(last if dash else first) - int(first) + 1 + len(out) > MAX_RUNS:
            raise ParameterError(name, f"= {text!r} gives more than {MAX_RUNS:,} values; a sweep has at most "
                                 f"{MAX_RUNS:,} runs")
        out.extend(range(int(first), int(last if dash else first) + 1))
    return tuple(out)


def parse_floats(text: str, name: str) -> tuple[float, ...]:
    """``"0.5,1"`` -> (0.5, 1.0); ParameterError naming ``name`` otherwise."""
    try:
        return tuple(float(part) for part in str(text).split(","))
    except ValueError:
        raise ParameterError(name, f"= {text!r}: give numbers separated by commas, e.g. 0.5,1") from None


def parse_cells(text: str) -> tuple[str, ...]:
    """``"panda,ur5"`` -> ("panda", "ur5")."""
    return tuple(part.strip() for part in str(text).split(","))


def spec_of(table: Mapping[str, Any], source: str = "the sweep") -> SweepSpec:
    """The spec of a sweep file's ``[sweep]`` table; LvibraError naming ``source`` and the key
    when a key is unknown or a value is wrong."""
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise LvibraError(f"{source}: [sweep] has no key {unknown[0]!r}; the keys are {', '.join(KEYS)}")
    values: dict[str, Any] = {}
    try:
        for key, value in table.items():
            if key in ("tables", "table_seed"):
                values[key] = value
                continue
            items = tuple(value) if isinstance(value, list) else (value,)
            if key == "sizes":
                items = tuple(s for item in items for s in parse_sizes(item)) if all(
                    isinstance(i, str) for i in items) else items
                if not all(isinstance(i, tuple) for i in items):
                    raise ParameterError("sizes", f"= {value!r}: give sizes as strings, e.g. [\"2x2\", \"3x3\"]")
            values[key] = items
        return SweepSpec(**values)
    except ParameterError as exc:
        raise LvibraError(f"{source}: [sweep] {exc.parameter} {exc.detail.removeprefix('= ')}") from None


def load_sweep(path: Path | str) -> SweepSpec:
    """The spec of a sweep file (TOML with a ``[sweep]`` table of :data:`KEYS`)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LvibraError(f"sweep file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LvibraError(f"cannot read sweep file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise LvibraError(f"sweep file {path} is not valid TOML: {exc}") from None
    extra = sorted(set(data) - {"sweep"})
    if extra or not isinstance(data.get("sweep"), dict):
        what = f"has a table {extra[0]!r}" if extra else "has no [sweep] table"
        raise LvibraError(f"sweep file {path} {what}; put the sweep's keys ({', '.join(KEYS)}) under [sweep]")
    return spec_of(data["sweep"], str(path))
