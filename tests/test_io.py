"""lvibra.io: atomic writes with the umask's permissions, rounded JSON, deterministic npz."""

from __future__ import annotations

import errno
import json
import os
import stat

import numpy as np
import pytest

from lvibra.errors import OutputError
from lvibra.io import atomic_write_bytes, deterministic_npz, dumps_json, read_npz, rounded, write_json


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_a_new_file_gets_the_permissions_the_umask_gives(tmp_path, umask):
    old = os.umask(umask)
    try:
        atomic_write_bytes(tmp_path / "f.bin", b"x")
        reference = tmp_path / "g.bin"
        reference.write_bytes(b"x")  # what open() gives under the same umask
    finally:
        os.umask(old)
    mode = stat.S_IMODE((tmp_path / "f.bin").stat().st_mode)
    assert mode == 0o666 & ~umask == stat.S_IMODE(reference.stat().st_mode)


def test_a_replaced_file_keeps_its_permissions(tmp_path):
    path = tmp_path / "f.json"
    path.write_text("{}")
    path.chmod(0o640)
    write_json(path, {"a": 1})
    assert stat.S_IMODE(path.stat().st_mode) == 0o640 and json.loads(path.read_text()) == {"a": 1}


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    path.write_text("old")

    def full(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    for where in ("fsync", "replace"):  # the disk fills while writing, or the rename fails
        with monkeypatch.context() as patch:
            patch.setattr(os, where, full)
            with pytest.raises(OutputError, match=f"cannot write {path}: No space left on device; the file was left"):
                atomic_write_bytes(path, b"new")
        assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_unwritable_targets_get_one_clear_error(tmp_path):
    with pytest.raises(OutputError, match="folder .* does not exist"):
        atomic_write_bytes(tmp_path / "no" / "f", b"")
    with pytest.raises(OutputError, match="exists and is not a regular file"):
        atomic_write_bytes(tmp_path, b"")
    with pytest.raises(OutputError, match="give a file name, not a folder"):
        atomic_write_bytes("", b"")


def test_json_floats_are_rounded_to_1e_9():
    assert dumps_json({"t": 7.7509999999999994, "dt": 0.009000000000000001}) == '{"t":7.751,"dt":0.009}'
    data = {"a": np.array([0.1 + 0.2, 1.0]), "b": (np.float64(1 / 3), np.int64(4), np.bool_(True)), "c": float("inf")}
    assert rounded(data) == {"a": [0.3, 1.0], "b": [0.333333333, 4, True], "c": float("inf")}
    for x in np.random.default_rng(0).uniform(-1e3, 1e3, 1000):
        assert abs(json.loads(dumps_json(float(x))) - x) <= 5e-10


def test_npz_bytes_depend_on_the_arrays_only(tmp_path):
    arrays = {"b": np.arange(5), "a": np.eye(2)}
    assert deterministic_npz(arrays) == deterministic_npz(dict(reversed(arrays.items())))
    atomic_write_bytes(tmp_path / "x.npz", deterministic_npz(arrays))
    back = read_npz(tmp_path / "x.npz")
    assert set(back) == {"a", "b"} and np.array_equal(back["a"], np.eye(2))
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(ValueError):
        read_npz(tmp_path / "bad.npz")
    with pytest.raises(FileNotFoundError):
        read_npz(tmp_path / "none.npz")


def test_two_outputs_or_an_output_and_an_input_cannot_be_one_file(tmp_path, monkeypatch):
    from lvibra.io import check_distinct

    monkeypatch.chdir(tmp_path)
    (tmp_path / "in.toml").write_text("x")
    check_distinct({"a": "x.json", "b": "y.json", "c": None}, {"cell": "in.toml"})
    with pytest.raises(OutputError, match="a and b are the same file"):
        check_distinct({"a": "x.json", "b": tmp_path / "x.json"}, {})
    with pytest.raises(OutputError, match="a in.toml is the cell this run reads"):
        check_distinct({"a": "in.toml"}, {"cell": tmp_path / "sub" / ".." / "in.toml"})
    (tmp_path / "link.toml").symlink_to(tmp_path / "in.toml")
    with pytest.raises(OutputError, match="is the cell this run reads"):
        check_distinct({"a": "link.toml"}, {"cell": "in.toml"})
