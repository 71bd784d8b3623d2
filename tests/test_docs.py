"""The documentation: the site builds with ``mkdocs build --strict`` (a broken link, anchor or
reference fails it), its reference names every command, option, cell-file field and public
name (checked against the typer app, the schema and ``lvibra.__all__``), the README stays a
short page whose links resolve, and ``--help`` leaves the line breaks to the terminal."""

from __future__ import annotations

import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from lvibra.cell.schema import SCHEMA
from lvibra.cell.sections import BODY_MODEL
from lvibra.cli.entry import command
from lvibra.cli.reference import commands
from tests.cli import lvibra

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
README_LINES = 250


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built as a user builds it: ``mkdocs build --strict`` in a fresh process."""
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "DISABLE_MKDOCS_2_WARNING": "true"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    return out


def _text(page: Path) -> str:
    """A built page's visible text, tags dropped, entities decoded, whitespace collapsed."""
    body = re.sub(r"<script.*?</script>", " ", page.read_text(), flags=re.DOTALL)
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", body)).split())


def _nav_pages(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _nav_pages(v)]
    return [p for item in nav for p in _nav_pages(item)]


def test_every_command_and_option_is_in_the_reference(site):
    text = _text(site / "reference" / "cli" / "index.html")
    root = command()
    seen = 0
    for words, cmd, _ in commands(root):
        if words:
            assert f"lvibra {' '.join(words)}" in text, words
        for param in cmd.params:
            if getattr(param, "hidden", False):
                continue
            names = [*param.opts, *param.secondary_opts] if param.param_type_name == "option" else [param.name.upper()]
            for name in names:
                assert name in text, (words, name)
            seen += 1
    assert seen > 100  # every command's options, not an empty walk


def test_every_cell_file_field_is_in_the_reference(site):
    text = _text(site / "reference" / "cell-fields" / "index.html")
    for section, (_, fields) in SCHEMA.items():
        assert f"[{section}]" in text, section
        for key in fields:
            assert f"{section}.{key}" in text, (section, key)
    for part in BODY_MODEL:  # the body model's default rows
        assert re.search(rf"{part.name} {part.force:g} {part.spring:g} {part.mass:g}", text), part
    assert "[[arms]]" in text and "tool_yaw" in text


def test_a_field_reads_its_range_and_default_from_the_schema(site):
    text = _text(site / "reference" / "cell-fields" / "index.html")
    # motion.period: its docstring, its default and its checker's words, on one row.
    assert re.search(r"motion\.period Sampling period of trajectories \[s\].*? 0\.001 a number in \[0\.0001, 0\.1\] \[s\]",
                     text)
    assert re.search(r"grid\.rows Number of rows \(along \+x\)\. required an integer in \[1, 8\]", text)


def test_every_public_name_is_in_the_api_reference(site):
    import lvibra

    page = (site / "reference" / "api" / "index.html").read_text()
    for name in lvibra.__all__:
        if name != "__version__":
            assert f'id="{lvibra._EXPORTS[name]}.{name}"' in page, name


def test_every_page_of_the_nav_is_written(site):
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    pages = _nav_pages(config["nav"])
    assert len(pages) >= 20
    for page in pages:
        built = site / (page.removesuffix(".md").removesuffix("index") + "/index.html").lstrip("/")
        words = len(_text(built).split())
        assert words > 400, f"{page} has {words} words: a stub"


def test_the_readme_is_short_and_its_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= README_LINES
    blocks = re.findall(r"^```bash\n(.*?)\n```", text, flags=re.DOTALL | re.MULTILINE)
    assert "lvibra train" in blocks[0] and "pytest" in blocks[1]  # the two commands .ci/run reads
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if not link.startswith(("http://", "https://"))]
    assert local
    for link in local:
        assert (ROOT / link).exists(), link


def test_help_leaves_the_line_breaks_to_the_terminal():
    """At 400 columns each command's description and each option's help is one line, whole: the
    docstrings' own line breaks do not show, and no bracket is taken for rich markup (``[s]``
    must be written ``\\[s]``, or rich drops it as a style)."""
    for words, cmd, ctx in commands(command()):
        out = lvibra(*words, "--help", env={"COLUMNS": "400", "TERMINAL_WIDTH": "400"}).stdout
        lines = [" ".join(line.strip(" │").split()) for line in out.splitlines()]
        if cmd.help:
            description = " ".join(cmd.help.split()).replace("\\[", "[")
            assert description in lines, (words, description)
        for param in cmd.params:
            record = param.get_help_record(ctx)
            if record and record[1]:
                first = " ".join(record[1].split("  [")[0].split()).replace("\\[", "[")
                assert any(first in line for line in lines), (words, param.name)
