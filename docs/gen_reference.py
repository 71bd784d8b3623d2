"""Writes the generated reference pages of the site at build time (run by mkdocs-gen-files).

The pages come from the code itself, so they cannot drift from it: the commands and options
from the typer app and the cell-file fields from the schema that validates them
(:mod:`lvibra.cli.reference`), the Python API from ``lvibra.__all__`` through mkdocstrings.
"""

from __future__ import annotations

import mkdocs_gen_files

import lvibra
from lvibra.cli.reference import cell_fields_page, cli_page

AREAS = {
    "Cells": "lvibra.cell.",
    "Kinematics": "lvibra.kinematics.",
    "Motion": "lvibra.motion.",
    "Several arms": "lvibra.task.",
    "Learning": "lvibra.learning.",
    "The society and the simulation": ("lvibra.society.", "lvibra.sim."),
    "Errors": "lvibra.errors",
}
"""The API page's sections, by the module a public name comes from."""


def api_page() -> str:
    """Every name of ``lvibra.__all__``, through mkdocstrings from its docstring, by area."""
    names = [n for n in lvibra.__all__ if n != "__version__"]
    lines = [
        "# Python API",
        "",
        "The public names, `lvibra.__all__`: `import lvibra` and use them as `lvibra.NAME` "
        "(everything else stays importable from the module that defines it; the modules are named "
        "under each heading). Scale-out is `lvibra.scale` and the safety audit `lvibra.audit`, "
        "documented at the end.",
        "",
    ]
    for area, prefix in AREAS.items():
        inside = [n for n in names if lvibra._EXPORTS[n].startswith(prefix)]
        lines += [f"## {area}", ""]
        for name in sorted(inside):
            lines += [f"::: {lvibra._EXPORTS[name]}.{name}", "    options:", "      heading_level: 3", ""]
        names = [n for n in names if n not in inside]
    assert not names, f"no area on the API page for {names}"
    lines += ["## Scale-out", "", "::: lvibra.scale", "    options:", "      heading_level: 3", "",
              "## The safety audit", "", "::: lvibra.audit", "    options:", "      heading_level: 3", ""]
    return "\n".join(lines)


for path, page in {"reference/cli.md": cli_page(), "reference/cell-fields.md": cell_fields_page(),
                   "reference/api.md": api_page()}.items():
    with mkdocs_gen_files.open(path, "w") as out:
        out.write(page)
