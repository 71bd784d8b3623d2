"""The ``lvibra`` command line: parses, calls the library, prints (one module per group of
commands; :mod:`lvibra.cli.entry` runs them, :mod:`lvibra.cli.launch` starts it)."""

from lvibra.cli.launch import main

__all__ = ["main"]
