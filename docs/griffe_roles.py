"""A griffe extension for the API page: the docstrings' reST roles (``:class:`~lvibra.x.Y```),
which lvibra's docstrings use and Markdown does not know, become Markdown code spans."""

from __future__ import annotations

from typing import Any

import griffe

from lvibra.cli.reference import markdown


class SphinxRoles(griffe.Extension):
    """Rewrites every docstring's roles as mkdocstrings loads it."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
