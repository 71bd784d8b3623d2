"""The public API: every exported name resolves; the library examples of the README and of the
architecture page run and print what they say."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import lvibra


def test_every_name_in_all_resolves():
    assert len(set(lvibra.__all__)) == len(lvibra.__all__)
    for name in lvibra.__all__:
        assert getattr(lvibra, name) is not None, name
    # What a user needs, not every internal: the rest stays importable from its module.
    assert 20 <= len(lvibra.__all__) <= 30  # curated: 25 for one arm, 4 for two
    assert sorted(lvibra.__all__, key=str.lower) == sorted(set(dir(lvibra)) & set(lvibra.__all__), key=str.lower)


def test_every_sub_package_all_resolves():
    import importlib

    for package in ("cell", "kinematics", "collision", "motion", "learning", "society", "sim", "viz", "envs"):
        module = importlib.import_module(f"lvibra.{package}")
        assert len(set(module.__all__)) == len(module.__all__), package
        for name in module.__all__:
            assert getattr(module, name) is not None, f"lvibra.{package}.{name}"


def test_package_is_typed():
    assert (Path(lvibra.__file__).parent / "py.typed").is_file()


ROOT = Path(__file__).resolve().parent.parent


def _python_block(page: Path, after: str) -> str:
    """The first Python code block of ``page`` after the line ``after``."""
    section = page.read_text().split(after, 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)


@pytest.mark.slow
def test_the_library_examples_run(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    readme = _python_block(ROOT / "README.md", "From Python")
    exec(compile(readme, "README.md", "exec"), {})
    out = capsys.readouterr().out
    printed = re.search(r"optimal ([\d.]+) s in (\d+) actions", out)
    assert printed and f"# {printed.group(0)}" in readme  # the output its comment shows
    page = ROOT / "docs" / "explanation" / "architecture.md"
    code = _python_block(page, "## The library from Python")
    exec(compile(code, str(page), "exec"), {})
    out = capsys.readouterr().out
    assert "moveTo(c4) from home" in out
    optimal, vibra = (float(x) for x in re.search(r"optimal ([\d.]+) s .* VIBRA ([\d.]+) s", out).groups())
    assert optimal < vibra
    assert "society: no piece left" in out and (tmp_path / "timeline.json").is_file()
