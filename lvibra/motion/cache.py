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
from importlib import metadata
from pathlib import Path

import numpy as np

from lvibra._version import __version__
from lvibra.cell.layout import ActionKind
from lvibra.cell.spec import CellSpec
from lvibra.errors import CacheError
from lvibra.io import atomic_write_bytes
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


def cache_key(spec: CellSpec) -> str:
    """SHA-256 over the cell's values (grid included), lvibra's version and sources, and the
    versions of the libraries that compute the model."""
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
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise CacheError(f"{path}: damaged cache entry ({exc})") from None
