"""Writing files: atomically, with the permissions the umask gives; rounded JSON; deterministic npz.

Every file lvibra writes goes through :func:`atomic_write_bytes`: readers see the old file or
the new one, never half of one, and a failure leaves the old file as it was.
"""

from __future__ import annotations

import io
import json
import math
import os
import secrets
import stat
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import OutputError

JSON_DIGITS = 9
"""Decimal places JSON floats are rounded to: 1e-9 of their unit (s, m, rad) at most."""


_TEMPORARY: set[Path] = set()
"""Files this process made for a while: the temporary files of writes in progress, locks."""


@contextmanager
def temporary(path: Path) -> Iterator[Path]:
    """Within the block, ``path`` is one of this process's temporary files: a stop at any
    moment removes it (:func:`discard_temporary_files`)."""
    _TEMPORARY.add(path)
    try:
        yield path
    finally:
        _TEMPORARY.discard(path)


def discard_temporary_files() -> None:
    """Remove this process's temporary files: the last act of a process that must stop at once
    (the command line on a signal), so that no stray file is left behind."""
    for path in list(_TEMPORARY):
        _remove(path)


def _remove(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:  # the folder went read-only: nothing more can be done
        pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_writable(path: Path | str) -> Path:
    """``path`` as a Path, or OutputError when a file could not be written there: the folder
    does not exist, or ``path`` is something other than a regular file (a folder, a device),
    or the system refuses the name (too long)."""
    path = Path(path)
    if not str(path) or path.name in ("", ".", ".."):
        raise OutputError(f"cannot write {str(path)!r}: give a file name, not a folder")
    directory = path.parent if str(path.parent) else Path(".")
    try:
        if not directory.is_dir():
            there = "is not a folder" if directory.exists() else "does not exist"
            raise OutputError(f"cannot write {path}: folder {directory} {there}")
        if path.exists() and not path.is_file():
            raise OutputError(f"cannot write {path}: it exists and is not a regular file")
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)[:80]!r}: {exc.strerror or exc}") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {path}: folder {directory} is not writable")
    return path


def check_distinct(outputs: dict[str, Path | str | None], inputs: dict[str, Path | str | None]) -> None:
    """OutputError when two of ``outputs`` are the same file, or an output is one of
    ``inputs`` (writing it would destroy what the run reads). Keys name the files in the
    message (a parameter or a flag); None values are left out."""
    def same(a: Path, b: Path) -> bool:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()

    named = [(name, Path(p)) for name, p in outputs.items() if p is not None and str(p)]
    read = [(name, Path(p)) for name, p in inputs.items() if p is not None and str(p)]
    for i, (name, path) in enumerate(named):
        for other, other_path in named[i + 1:]:
            if same(path, other_path):
                raise OutputError(f"{name} and {other} are the same file {path}; give each output its own file")
        for other, other_path in read:
            if same(path, other_path):
                raise OutputError(f"{name} {path} is the {other} this run reads; write the output elsewhere")


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half.

    The bytes go to a temporary file in the same folder, are flushed to disk, then renamed over
    ``path``. A new file gets the permissions the umask gives (as ``open`` would); a file that
    is replaced keeps its own.
    """
    path = check_writable(path)
    directory = path.parent if str(path.parent) else Path(".")
    mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o666 & ~_umask()
    tmp = directory / f".{path.name}.{secrets.token_hex(6)}.tmp"
    with temporary(tmp):  # before it exists: a stop at any moment finds it
        _write_and_rename(tmp, path, data, mode)


def _write_and_rename(tmp: Path, path: Path, data: bytes, mode: int) -> None:
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except OSError as exc:  # a full disk, a folder made read-only meanwhile, a quota
        _remove(tmp)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}; the file was left as it was") from None
    except BaseException:
        _remove(tmp)
        raise


def atomic_write_text(path: Path | str, text: str) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def rounded(data: Any) -> Any:
    """``data`` with every float (numpy arrays and scalars included) rounded to
    :data:`JSON_DIGITS` places, so ``7.7509999999999994`` prints as ``7.751``; tuples and numpy
    arrays become lists. Non-finite floats stay as they are."""
    if isinstance(data, float | np.floating):
        value = float(data)
        return round(value, JSON_DIGITS) if math.isfinite(value) else value
    if isinstance(data, np.ndarray):
        if data.dtype.kind == "f":
            return np.round(data, JSON_DIGITS).tolist()
        return data.tolist()
    if isinstance(data, dict):
        return {k: rounded(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [rounded(v) for v in data]
    if isinstance(data, np.integer):
        return int(data)
    if isinstance(data, np.bool_):
        return bool(data)
    return data


def dumps_json(data: Any) -> str:
    """Compact JSON of ``data`` with rounded floats (:func:`rounded`)."""
    return json.dumps(rounded(data), separators=(",", ":"))


def write_json(path: Path | str, data: Any) -> None:
    """Write ``data`` as compact JSON with rounded floats, atomically."""
    atomic_write_text(path, dumps_json(data) + "\n")


def deterministic_npz(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` (readable by ``numpy.load``) whose bytes depend on the arrays only: sorted
    entries, a fixed date, no compression."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as archive:
        for name in sorted(arrays):
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            archive.writestr(info, buffer.getvalue())
    return out.getvalue()


def read_npz(path: Path | str) -> dict[str, np.ndarray]:
    """Every array of an npz file (no pickles). Raises FileNotFoundError when there is no file,
    ValueError when it is not a regular file (a FIFO would block), is damaged or is not an npz,
    or when an array's header claims more bytes than its entry holds (nothing that large is
    allocated); callers turn these into their own errors."""
    path = Path(path)
    try:
        if not path.is_file():
            if not path.exists():
                raise FileNotFoundError(path)
            raise ValueError("not a regular file")
        # An npz is a zip of .npy files; each header is checked before its array is read.
        arrays = {}
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                _check_npy_size(archive, info)
                with archive.open(info) as handle:
                    arrays[info.filename.removesuffix(".npy")] = np.lib.format.read_array(handle, allow_pickle=False)
        return arrays
    except FileNotFoundError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, MemoryError, RecursionError) as exc:
        raise ValueError(str(exc) or type(exc).__name__) from None


_NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
"""The .npy versions lvibra reads, and the reader of each one's header."""


def _check_npy_size(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> None:
    """ValueError when the .npy entry's header says its array is larger than the entry."""
    with archive.open(info) as handle:
        version = np.lib.format.read_magic(handle)
        if version not in _NPY_HEADERS:
            raise ValueError(f"{info.filename} is a .npy of version {version}, not 1.0 or 2.0")
        shape, _, dtype = _NPY_HEADERS[version](handle)
        header = handle.tell()
    size = math.prod(shape) * dtype.itemsize
    if dtype.hasobject or size > info.file_size - header:
        raise ValueError(f"{info.filename} claims {size:,} bytes of {shape} {dtype} but holds {info.file_size - header:,}")
