"""Files lvibra writes: trajectories (JSON, CSV) and motion models (JSON), always atomically."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

from lvibra.errors import LvibraError, TrajectoryFormatError
from lvibra.motion.trajectory import Trajectory


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half.

    The bytes go to a temporary file in the same folder, are flushed to disk, then renamed over
    ``path``.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise LvibraError(f"cannot write {path}: folder {directory} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path | str, text: str) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: Path | str, data: object) -> None:
    """Write ``data`` as JSON, atomically."""
    atomic_write_text(path, json.dumps(data, separators=(",", ":")) + "\n")


def trajectory_csv(trajectory: Trajectory) -> str:
    """One row per sample: ``t, segment, q_<joint>..., qd_<joint>..., qdd_<joint>...``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = trajectory.joint_names
    writer.writerow(
        ["t", "segment"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names]
        + [f"qdd_{n}" for n in names]
    )
    labels = [trajectory.segments[i].label for i in trajectory.segment_index()] if trajectory.segments else []
    for k in range(len(trajectory.t)):
        writer.writerow(
            [repr(float(trajectory.t[k])), labels[k]]
            + [repr(float(v)) for v in trajectory.q[k]]
            + [repr(float(v)) for v in trajectory.qd[k]]
            + [repr(float(v)) for v in trajectory.qdd[k]]
        )
    return out.getvalue()


def write_trajectory(path: Path | str, trajectory: Trajectory) -> None:
    """Write a trajectory as JSON, or as CSV when ``path`` ends in ``.csv``; atomically."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        atomic_write_text(path, trajectory_csv(trajectory))
    elif path.suffix.lower() == ".json":
        write_json(path, trajectory.to_dict())
    else:
        raise LvibraError(f"trajectory file {str(path)!r}: use a .json or .csv name")


def read_trajectory(path: Path | str) -> Trajectory:
    """Read a trajectory JSON file written by lvibra."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise TrajectoryFormatError(f"{path}: cannot read trajectory JSON: {exc}") from None
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"{path}: a trajectory file holds a JSON object")
    return Trajectory.from_dict(data)
