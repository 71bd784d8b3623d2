"""The modes of the learning layer, one StrEnum each: one spelling, and the CLI's choices.

Every function that takes a mode accepts the member or its string; :func:`choose` turns either
into the member, or raises :class:`ParameterError` naming the library's parameter and listing
the valid values.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

from lvibra.errors import ParameterError


class Reward(StrEnum):
    """What a step of the cell MDP earns."""

    TIME = "time"
    """Minus the step's duration [s] from the motion model (the kinematic cell)."""
    PAPER = "paper"
    """The paper's +-1 shaping of section 6 on the abstract grid."""


class Solver(StrEnum):
    """Who plans a start table."""

    EXACT = "exact"
    """The exact optimum (value iteration over the reachable configurations)."""
    CLOSED_FORM = "closed-form"
    """The one-arm optimum in closed form (lvibra.learning.solvers.closed_form), at any grid size."""
    GREEDY = "greedy"
    """The nearest piece next, cleaning only the piece that needs it."""
    FIXED = "fixed"
    """VIBRA's fixed authority: clean every trash first, then assemble."""
    POLICY = "policy"
    """A learned policy file."""
    ONE_ARM = "one-arm"
    """Two-arm cells: the faster arm alone with its optimum, the other waiting at home."""


HUMAN_AWARE = "human-aware"
"""The built-in policy that sees the people (``--policy human-aware``, :mod:`lvibra.learning.solvers.aware`)."""


class QInit(StrEnum):
    """The initial Q-values of a training run."""

    ZERO = "zero"
    """Q = 0 on every valid action."""
    BOUND = "bound"
    """Minus a lower bound of the time still needed (time reward; CellMDP.remaining_bound)."""


class Architecture(StrEnum):
    """Which Q-network a neural policy uses (the CLI's ``--net``)."""

    CELLS = "cells"
    """Parameters shared across cells (neural_net.CellQNet): any grid size."""
    MLP = "mlp"
    """The paper's MLP over the whole state (neural_net.FlatMLP): the grid size it learned."""
    ATTENTION = "attention"
    """Self-attention over the cells as tokens, the arm a token too (neural_net.AttentionQNet):
    any grid size, and nothing it reads grows with the grid."""


class ShapingName(StrEnum):
    """The readings of the paper's +-1 shaping (see :mod:`lvibra.learning.shaping`)."""

    TEXT = "text"
    """Section 6's prose, case by case."""
    TABLE1 = "table1"
    """What Table 1's twelve numbers were produced with."""


Mode = TypeVar("Mode", bound=StrEnum)


def choose(kind: type[Mode], value: Mode | str, parameter: str) -> Mode:
    """``value`` as a member of ``kind``; ParameterError naming ``parameter`` when it is none."""
    try:
        return kind(value)
    except ValueError:
        valid = ", ".join(m.value for m in kind)
        raise ParameterError(parameter, f"{str(value)!r} is unknown; use one of: {valid}") from None
