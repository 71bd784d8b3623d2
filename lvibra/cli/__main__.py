"""``python -m lvibra.cli``: the ``lvibra`` command."""

from lvibra.cli.launch import main

main()
