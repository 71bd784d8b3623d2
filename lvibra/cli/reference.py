"""The generated pages of the documentation's reference: every command with its options, read
from the typer app, and every cell-file field, read from the schema that validates it.

``docs/gen_reference.py`` writes them into the site at build time, so the reference cannot
drift from the code; ``tests/test_docs.py`` checks the built pages name every command, option
and field.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Iterator
from typing import Any

import typer

from lvibra.cell import sections
from lvibra.cell.schema import _OPTIONAL_SECTIONS, SCHEMA
from lvibra.cell.shared import ARM_SECTIONS, MAX_ARMS
from lvibra.errors import CellSpecError


def commands(root: Any) -> Iterator[tuple[tuple[str, ...], Any, typer.Context]]:
    """Every command under ``root`` (the app as one click group), depth first, as (its words
    after ``lvibra``, the command, its context); groups are yielded before their commands."""
    def walk(cmd: Any, words: tuple[str, ...], parent: typer.Context | None) -> Iterator[Any]:
        ctx = typer.Context(cmd, info_name=words[-1] if words else "lvibra", parent=parent)
        yield words, cmd, ctx
        for name in getattr(cmd, "commands", {}):
            yield from walk(cmd.commands[name], (*words, name), ctx)

    yield from walk(root, (), None)


_ROLE = re.compile(r":(?:class|func|data|mod|meth|attr|exc):`(~?)([\w.]+)`")


def markdown(text: str) -> str:
    """reST roles of a docstring (``:class:`~lvibra.x.Y```) as Markdown code (`` `Y` ``); a
    leading ``~`` keeps only the last name, as Sphinx shows it."""
    def code(match: re.Match[str]) -> str:
        tilde, name = match.groups()
        return f"`{name.rsplit('.', 1)[-1] if tilde else name}`"

    return _ROLE.sub(code, text).replace("``", "`")


def _cell(text: str) -> str:
    """Text for one cell of a Markdown table: one line, pipes and brackets escaped (a help
    text's ``\\[`` is rich's escape of a bracket)."""
    return markdown(" ".join(text.split())).replace("|", "\\|").replace("\\[", "[").replace("[", "\\[")


def _paragraphs(text: str) -> str:
    """A docstring as Markdown paragraphs (its single line breaks are the source's, not the
    text's)."""
    return "\n\n".join(markdown(" ".join(p.split())) for p in inspect.cleandoc(text).split("\n\n"))


def _options_table(cmd: Any, ctx: typer.Context) -> list[str]:
    rows = []
    for param in cmd.params:
        if getattr(param, "hidden", False):
            continue
        record = param.get_help_record(ctx)
        if record is None:
            continue
        names, help_text = record
        flags = f"`{param.name.upper()}` (argument)" if param.param_type_name == "argument" else f"`{names}`"
        required = " **required**" if param.required else ""
        rows.append(f"| {flags}{required} | {_cell(help_text)} |")
    if not rows:
        return []
    return ["| option | what it does |", "|---|---|", *rows, ""]


def cli_page() -> str:
    """The reference of the command line: every command, its usage, its help and a table of its
    options as ``--help`` gives them."""
    from lvibra.cli.entry import command

    root = command()
    lines = [
        "# Commands",
        "",
        "Every command of `lvibra`, generated from the command line itself when the site is built, so",
        "it says what `lvibra COMMAND --help` says. Every command takes `-h`/`--help`; results go to",
        "stdout, progress and status lines to stderr; bad input is one line on stderr and exit status 2.",
        "",
    ]
    for words, cmd, ctx in commands(root):
        if not words:
            lines += [_paragraphs(cmd.help or ""), ""]
            lines += _options_table(cmd, ctx)
            continue
        name = " ".join(("lvibra", *words))
        depth = "#" * min(len(words) + 1, 4)
        lines += [f"{depth} `{name}`", ""]
        usage = cmd.get_usage(ctx).removeprefix("Usage: ")
        lines += ["```text", usage, "```", ""]
        if cmd.help:
            lines += [_paragraphs(cmd.help), ""]
        lines += _options_table(cmd, ctx)
        subcommands = getattr(cmd, "commands", {})
        if subcommands:
            lines += ["Commands: " + ", ".join(f"`{name} {sub}`" for sub in subcommands), ""]
    return "\n".join(lines)


def field_docs(cls: type) -> dict[str, str]:
    """Each field of a section dataclass -> its attribute docstring (the string literal under
    it in the class body), whitespace collapsed."""
    source = inspect.getsource(cls)
    found: dict[str, str] = {}
    pattern = re.compile(r'^    (\w+): [^\n]+\n    """(.*?)"""', re.DOTALL | re.MULTILINE)
    for name, doc in pattern.findall(source):
        found[name] = " ".join(doc.split())
    return found


class _Probe:
    """A value no checker takes, so that its error says what it would take."""

    def __repr__(self) -> str:
        return "PROBE"


def allowed(section: str, key: str) -> str:
    """What the field ``section.key`` may hold, in the words of its own checker's error."""
    check, _ = SCHEMA[section][1][key]
    try:
        check(f"{section}.{key}", _Probe())
    except CellSpecError as exc:
        text = str(exc)
        return text.split("expected ", 1)[1] if "expected " in text else text
    raise AssertionError(f"{section}.{key} took a probe value")  # pragma: no cover


def _default(cls: type, key: str) -> str:
    field = {f.name: f for f in dataclasses.fields(cls)}[key]
    if field.default is dataclasses.MISSING:
        return "required"
    value = field.default
    if value == () or value == "":
        return f"`{value!r}` (none)" if value == "" else "none"
    if isinstance(value, tuple) and value and all(isinstance(v, sections.BodyPart) for v in value):
        return "ISO/TS 15066 Tables A.2 and A.3 (below)"
    return f"`{list(value) if isinstance(value, tuple) else value}`"


def cell_fields_page() -> str:
    """The reference of the cell file: every section and field, with its meaning and unit, its
    default (or that it is required) and the values it may take, each read from the schema."""
    lines = [
        "# Cell-file fields",
        "",
        "Every field of a cell file, generated from the schema that validates it "
        "(`lvibra.cell.schema`) when the site is built: its meaning and unit (the field's docstring "
        "in `lvibra.cell.sections`), its default, and the values it may take, in the words of the "
        "error a wrong value gets. Units are SI. How the files are found, the shipped cells and "
        "where their numbers come from are on [Cell files](cell-files.md).",
        "",
        "The top level holds `name` (the cell's name, a non-empty string) and the sections below. "
        f"A cell of several arms (up to {MAX_ARMS}) lists them as `[[arms]]` entries, each with a "
        f"`name`, an optional `tool_yaw` [rad] and its own {', '.join(f'`[{s}]`' for s in ARM_SECTIONS)}"
        " sections (written `[arms.robot]` and so on); the other sections are the cell's, shared by "
        "its arms.",
        "",
    ]
    for section, (cls, fields) in SCHEMA.items():
        optional = " (optional)" if section in _OPTIONAL_SECTIONS else ""
        lines += [f"## `[{section}]`{optional}", "", _paragraphs(cls.__doc__ or ""), ""]
        docs = field_docs(cls)
        lines += ["| field | meaning | default | allowed |", "|---|---|---|---|"]
        for key in fields:
            if key not in docs:  # the reference says what every field means: the build fails without it
                raise ValueError(f"{cls.__name__}.{key} has no docstring (the string under it) to say what {section}.{key} is")
            lines.append(f"| `{section}.{key}` | {_cell(docs[key])} | {_cell(_default(cls, key))} | "
                         f"{_cell(allowed(section, key))} |")
        lines.append("")
    lines += ["## The body model (`[safety.body.PART]`)", "",
              "The rows `safety.mode = \"pfl\"` uses; a cell file may give a row for any of these parts "
              f"(never for {' or '.join(sections.PROTECTED)}, which keep the separation), each with all three "
              "values. The defaults:", "",
              "| part | force [N] | spring [N/mm] | mass [kg] |", "|---|---|---|---|"]
    for part in sections.BODY_MODEL:
        lines.append(f"| `{part.name}` | {part.force:g} | {part.spring:g} | {part.mass:g} |")
    lines.append("")
    return "\n".join(lines)
