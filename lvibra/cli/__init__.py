"""The ``lvibra`` command line: parses, calls the library, prints (one module per group of
commands; :mod:`lvibra.cli.entry` runs them)."""

from lvibra.cli.entry import main

__all__ = ["main"]
