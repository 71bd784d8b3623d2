"""The paper's +-1 reward shaping (section 6), and its reward table on the abstract grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import IS_PIECE, Content
from lvibra.learning.modes import ShapingName, choose


@dataclass(frozen=True)
class PaperShaping:
    """The +-1 rewards of the paper's section 6, one value per case."""

    name: ShapingName
    move_from_piece: float
    """Moving while the arm is over a P or PT cell (the move goes elsewhere)."""
    move_onto_piece: float
    """A move that brings the arm over a P or PT cell (from another cell)."""
    move_stay_on_piece: float
    """moveTo the cell the arm is already over, when it holds P or PT."""
    clean_piece_trash: float
    """clean at PT."""
    clean_piece_or_empty: float
    """clean at P or *."""
    clean_trash: float
    """clean at T."""
    assemble_piece: float
    """assemble at P."""
    assemble_piece_trash: float
    """assemble at PT."""
    assemble_trash_or_empty: float
    """assemble at T or *."""

    @property
    def assemble_by_content(self) -> np.ndarray:
        """(C,) the reward of an assemble, indexed by the content digit of the cell."""
        other = self.assemble_trash_or_empty
        return _by_content({Content.PIECE: self.assemble_piece, Content.PIECE_TRASH: self.assemble_piece_trash}, other)

    @property
    def clean_by_content(self) -> np.ndarray:
        """(C,) the reward of a clean, indexed by the content digit of the cell."""
        other = self.clean_piece_or_empty
        return _by_content({Content.PIECE_TRASH: self.clean_piece_trash, Content.TRASH: self.clean_trash}, other)


def _by_content(values: dict[Content, float], other: float) -> np.ndarray:
    return np.array([values.get(c, other) for c in Content], dtype=float)


SHAPINGS = {
    # The section's prose, case by case: penalised for moving while over P or PT, for cleaning
    # P or *, for assembling T, PT or *; rewarded for a move onto P or PT, for cleaning PT, for
    # assembling P. A move from one piece onto another gets both (sum 0).
    ShapingName.TEXT: PaperShaping(ShapingName.TEXT, -1, +1, -1, +1, -1, 0, +1, -1, -1),
    # What Table 1's twelve numbers were produced with: with gamma = 0.9 these rewards give all
    # twelve within 0.05, while the prose's give four of them about 1.0 off (for instance
    # Q([P,T], clean) = 0.89 in the table, but -1 + 0.9 * 1 = -0.1 under the prose). Only the
    # actions on a piece are scored: assemble P +1, clean PT +1, assemble PT -1, and a null
    # move over a piece -1.
    ShapingName.TABLE1: PaperShaping(ShapingName.TABLE1, 0, 0, -1, +1, 0, 0, +1, -1, 0),
}
"""The shapings by name."""


def shaping_named(name: ShapingName | str) -> PaperShaping:
    """The shaping called ``name``; ParameterError (parameter ``shaping``) for another name."""
    return SHAPINGS[choose(ShapingName, name, "shaping")]


def shaped_rewards(layout: Layout, digits: np.ndarray, shaping: PaperShaping) -> np.ndarray:
    """(L, M, A) the shaping's reward of every action in every state of the abstract grid.

    ``digits`` is (M, N): the content digit of every cell in each configuration. The arm is
    always over a cell (``layout.stations`` is False).
    """
    n, m = layout.n_cells, len(digits)
    reward = np.zeros((layout.n_locations, m, layout.n_actions))
    onto = IS_PIECE[digits]  # (M, N): a move to cell j lands on a piece
    for location in range(layout.n_locations):
        cell = layout.cell_at(location)
        here = digits[:, cell]
        here_piece = IS_PIECE[here]
        for j in range(n):
            move = layout.move_action(j)
            if j == cell:
                reward[location, :, move] = np.where(here_piece, shaping.move_stay_on_piece, 0.0)
            else:
                reward[location, :, move] = (np.where(here_piece, shaping.move_from_piece, 0.0)
                                             + np.where(onto[:, j], shaping.move_onto_piece, 0.0))
        reward[location, :, layout.assemble_action] = shaping.assemble_by_content[here]
        reward[location, :, layout.clean_action] = shaping.clean_by_content[here]
    return reward
