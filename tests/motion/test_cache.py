"""The motion-model cache is only a cache: a damaged entry is rebuilt, never trusted; an
unusable folder is passed over; entry names cannot leave the folder or match other cells."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.errors import CacheWarning
from lvibra.motion.build import build_motion_model
from lvibra.motion.cache import cache_key, cache_path
from tests.cli import launched


def _durations(model):
    return np.concatenate([model.move_s.ravel(), model.assemble_s, model.assemble_fail_s, model.clean_s])


@pytest.fixture
def cell(tmp_path, panda_model):
    """The panda 2x2 cell, its cache folder with a good entry, and that entry's path."""
    spec = load_cell("panda")
    build_motion_model(spec, cache_dir=tmp_path)
    return spec, tmp_path, cache_path(spec, cache_key(spec), tmp_path), _durations(panda_model)


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def _damage(kind, path):
    if kind == "truncated":
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(b"PK\x03\x04" + bytes(range(256)) * 4)
    else:
        with np.load(path, allow_pickle=False) as data:
            duration, q0, meta = data["step_duration"].copy(), data["step_q0"].copy(), str(data["meta"])
        if kind == "nan duration":
            duration[3] = np.nan
            _rewrite(path, step_duration=duration)
        elif kind == "negative duration":
            duration[5] = -1.0
            _rewrite(path, step_duration=duration)
        elif kind in ("zero durations", "huge durations"):
            _rewrite(path, step_duration=np.full_like(duration, 0.0 if kind == "zero durations" else 1e300))
        elif kind == "faster than the limits":
            _rewrite(path, step_duration=duration / 3)
        elif kind == "array header lies":
            _rewrite(path, step_q0=np.zeros((2, 2)))
            data = path.read_bytes().replace(b"'shape': (2, 2)", b"'shape': (10000000000, 7)")
            path.write_bytes(data)
        elif kind == "short q":
            _rewrite(path, step_q0=q0[:, :3])
        elif kind == "missing move":
            data = json.loads(meta)
            data["primitives"] = [p for p in data["primitives"] if not (p[0] == "move" and p[1] == "c1")]
            _rewrite(path, meta=np.array(json.dumps(data)))


@pytest.mark.parametrize("kind", ["truncated", "empty", "garbage", "nan duration", "negative duration",
                                  "zero durations", "huge durations", "faster than the limits", "array header lies",
                                  "short q", "missing move"])
def test_a_damaged_entry_is_rebuilt_and_replaced(cell, kind):
    spec, folder, path, truth = cell
    _damage(kind, path)
    with pytest.warns(CacheWarning, match="damaged cache entry.*rebuilding it"):
        model = build_motion_model(spec, cache_dir=folder)
    assert not model.from_cache and np.array_equal(_durations(model), truth)
    again = build_motion_model(spec, cache_dir=folder)  # the entry was replaced by a good one
    assert again.from_cache and np.array_equal(_durations(again), truth)


def test_an_unusable_cache_folder_is_passed_over(tmp_path, panda_model):
    spec = load_cell("panda")
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with pytest.warns(CacheWarning, match="cannot write the motion-model cache"):
        model = build_motion_model(spec, cache_dir=blocked)
    assert np.array_equal(_durations(model), _durations(panda_model)) and blocked.read_text() == "not a folder"
    entry = cache_path(spec, cache_key(spec), tmp_path)
    entry.mkdir()  # a folder where the entry should be
    with pytest.warns(CacheWarning, match="not a regular file"):
        build_motion_model(spec, cache_dir=tmp_path)
    assert entry.is_dir()


@pytest.mark.slow
def test_entry_names_stay_in_the_folder_and_touch_no_other_cell(tmp_path, panda_model):
    spec = load_cell("panda")
    build_motion_model(spec, cache_dir=tmp_path)
    (other,) = tmp_path.iterdir()
    for name in ("*", "../x/y", ".hidden", "panda-2x2-*"):
        odd = dataclasses.replace(spec, name=name)
        path = cache_path(odd, cache_key(odd), tmp_path)
        assert path.parent == tmp_path and "*" not in path.name and "/" not in path.name
        assert not path.name.startswith(".")
        build_motion_model(odd, cache_dir=tmp_path)
        assert other.is_file() and path.is_file()
    assert not (tmp_path.parent / "x").exists()


@pytest.mark.slow
def test_the_cli_warns_in_one_line_and_goes_on(cell):
    _spec, folder, path, _ = cell
    _damage("truncated", path)
    result = launched("plan", "--table", "P,*;*,*", "--json", env={"LVIBRA_CACHE_DIR": str(folder)})
    assert result.returncode == 0, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lvibra: warning: ") and "rebuilding it" in lines[0]
    assert json.loads(result.stdout)["done"] is True
