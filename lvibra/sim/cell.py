"""Transitional: the names that lived here before the simulator was split by role.

:class:`CellSimulator` is in :mod:`lvibra.sim.simulator`, :class:`SimResult` in
:mod:`lvibra.sim.result`, and the authority modes are :class:`lvibra.society.authority.Authority`.
Kept only until ``lvibra/__init__.py``, ``cli.py`` and ``tests/test_behaviour.py`` import from
those modules; then this file goes.
"""

from __future__ import annotations

from lvibra.sim.result import SimResult
from lvibra.sim.simulator import CellSimulator
from lvibra.society.authority import Authority

__all__ = ["CellSimulator", "SimResult", "check_authority"]


def check_authority(authority: Authority | str) -> None:
    """Raise ParameterError unless ``authority`` names an :class:`Authority`."""
    Authority.parse(authority)
