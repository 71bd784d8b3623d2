"""``python -m lvibra.cli``: the ``lvibra`` command."""

from lvibra.cli.entry import main

main()
