"""The motion-model cache: one ``.npz`` per cell and grid, keyed by everything it depends on.

The key is a SHA-256 over the cell's values (grid included), lvibra's version, the sources that
compute a model and the versions of the libraries that do, so any change rebuilds. A damaged or
stale entry is rebuilt, never trusted.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from lvibra._version import __version__
from lvibra.cell.layout import ActionKind
from lvibra.cell.schema import DWELL
from lvibra.cell.spec import CellSpec
from lvibra.errors import CacheError
from lvibra.io import atomic_write_bytes, read_npz
from lvibra.kinematics.urdf import robot_file
from lvibra.motion.model import MotionModel
from lvibra.motion.primitive import Primitive, Step
from lvibra.motion.ruckig_adapter import RuckigLimits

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


def _robot_files(spec: CellSpec) -> str:
    """SHA-256 of the URDF and SRDF the cell names: a cell file of one's own keeps its paths
    when its robot changes, and two folders may hold different robots under the same name."""
    digest = hashlib.sha256()
    for key in ("urdf", "srdf"):
        if getattr(spec.robot, key):
            digest.update(robot_file(spec, key).read_bytes())
    return digest.hexdigest()


def cache_key(spec: CellSpec) -> str:
    """SHA-256 over the cell's values (grid included), the contents of its URDF and SRDF,
    lvibra's version and sources, and the versions of the libraries that compute the model."""
    versions = {}
    for name in _LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "?"
    text = json.dumps(
        {"cell": spec.digest(), "robot": _robot_files(spec), "lvibra": __version__, "code": _code_fingerprint(), "libs": versions,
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


def _entry_stem(spec: CellSpec) -> str:
    """The cell's name made safe as a file name (no folders, no glob patterns, at most 64
    characters), and its grid."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", spec.name).lstrip(".")[:64] or "_"  # the key tells names apart
    return f"{name}-{spec.grid.rows}x{spec.grid.cols}"


def cache_path(spec: CellSpec, key: str, cache_dir: Path | None = None) -> Path:
    """Where the model of ``spec`` under ``key`` is cached: ``<name>-<rows>x<cols>-<key>.npz``
    in the cache folder, the name sanitised."""
    directory = cache_dir or default_cache_dir()
    return directory / f"{_entry_stem(spec)}-{key[:16]}.npz"


def save_model(model: MotionModel, path: Path) -> None:
    """Write ``model`` to ``path`` atomically; older entries of the same cell and grid go."""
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
    # Older entries of the same cell and grid go: the same stem, another 16-digit key.
    stem = path.name.rsplit("-", 1)[0]
    entry = re.compile(rf"{re.escape(stem)}-[0-9a-f]{{16}}\.npz")
    for old in path.parent.iterdir():
        if old != path and entry.fullmatch(old.name) and old.is_file():
            old.unlink(missing_ok=True)


_FLOATS = ("velocity", "acceleration", "jerk", "lower", "upper", "location_xyz", "location_q", "step_q0",
           "step_q1", "step_duration")


def _check_plausible(arrays: dict[str, np.ndarray], meta: dict) -> None:
    """ValueError unless the entry's arrays have the shapes, finiteness and signs a model has."""
    n, locations, steps = len(meta["joint_names"]), len(meta["locations"]), len(meta["step_labels"])
    shapes = {"velocity": (n,), "acceleration": (n,), "jerk": (n,), "lower": (n,), "upper": (n,),
              "location_xyz": (locations, 3), "location_q": (locations, n), "step_q0": (steps, n),
              "step_q1": (steps, n), "step_duration": (steps,), "step_dwell": (steps,)}
    for name, shape in shapes.items():
        if arrays[name].shape != shape:
            raise ValueError(f"{name} has shape {arrays[name].shape}, expected {shape}")
    for name in _FLOATS:
        if not np.all(np.isfinite(arrays[name])):
            raise ValueError(f"{name} holds values that are not finite")
    if np.any(arrays["step_duration"] < 0) or not all(np.all(arrays[k] > 0) for k in ("velocity", "acceleration", "jerk")):
        raise ValueError("negative durations or limits that are not > 0")
    if locations != meta["rows"] * meta["cols"] + 2 or not meta["period"] > 0:
        raise ValueError(f"{locations} locations for a {meta['rows']}x{meta['cols']} grid, period {meta['period']}")
    _check_durations(arrays, float(meta["period"]))


def _check_durations(arrays: dict[str, np.ndarray], period: float) -> None:
    """ValueError unless every step takes as long as its joint line allows: a move at least
    its length over the path's velocity limit, at most the rest-to-rest jerk-limited time
    L/v + v/a + a/j (with room for rounding to the period); a dwell within the cell file's
    range of dwells (DWELL)."""
    delta = arrays["step_q1"] - arrays["step_q0"]
    length = np.linalg.norm(delta, axis=1)
    duration = arrays["step_duration"]
    moving = length > 0
    u = np.abs(delta[moving]) / length[moving, None]
    with np.errstate(divide="ignore"):
        v, a, j = (np.min(arrays[k][None, :] / u, axis=1) for k in ("velocity", "acceleration", "jerk"))
    fastest = length[moving] / v
    slowest = 1.5 * (fastest + v / a + a / j) + 2 * period
    if np.any(duration[moving] < fastest * (1 - 1e-6)) or np.any(duration[moving] > slowest):
        raise ValueError("step durations outside what the joint limits give for their lines")
    if np.any(duration[~moving] > DWELL.hi):
        raise ValueError(f"a dwell longer than {DWELL.hi:g} s")


def load_model(path: Path, key: str | None = None) -> MotionModel:
    """Read a cached model; raises CacheError when it is damaged (unreadable, or with shapes,
    values or structure no model has) or, with ``key``, stale."""
    try:
        arrays = read_npz(path)
        meta = json.loads(str(arrays["meta"]))
        if meta.get("format") != CACHE_FORMAT or (key is not None and meta["key"] != key):
            raise CacheError(f"{path}: cache entry is stale")
        _check_plausible(arrays, meta)
        labels = meta["step_labels"]
        q0, q1 = arrays["step_q0"], arrays["step_q1"]
        duration, dwell = arrays["step_duration"], arrays["step_dwell"]
        steps = [
            Step(labels[k], q0[k], q1[k], float(duration[k]), bool(dwell[k]))
            for k in range(len(labels))
        ]
        by_kind: dict[ActionKind, list[Primitive]] = {a: [] for a in ActionKind}
        for action, start, end, cell, first, count in meta["primitives"]:
            kind = ActionKind(action)
            by_kind[kind].append(Primitive(kind, start, end, cell, tuple(steps[first : first + count])))
        locations = tuple(meta["locations"])
        cells = locations[1:-1]
        moves_by = {(p.start, p.cell): p for p in by_kind[ActionKind.MOVE]}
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
            assembles=tuple(by_kind[ActionKind.ASSEMBLE]),
            assemble_fails=tuple(by_kind[ActionKind.ASSEMBLE_FAIL]),
            cleans=tuple(by_kind[ActionKind.CLEAN]),
            key=meta["key"],
        )
    except CacheError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, EOFError, zipfile.BadZipFile,
            MemoryError, RecursionError) as exc:
        raise CacheError(f"{path}: damaged cache entry ({type(exc).__name__}: {exc})") from None
