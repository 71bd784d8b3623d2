"""Cell descriptions: the validated cell file, the grid, the table and the MDP's encoding."""

from lvibra.cell.fixtures import Box, bin_box, fixture_boxes, part_boxes, table_box
from lvibra.cell.grid import Grid
from lvibra.cell.layout import HOME, PACK, ActionKind, Controller, Layout, Outcome, cell_name
from lvibra.cell.spec import CellSpec, available_cells, load_cell, robots_dir
from lvibra.cell.table import Content, Deed, TableState

__all__ = [
    "HOME",
    "PACK",
    "ActionKind",
    "Box",
    "CellSpec",
    "Content",
    "Controller",
    "Deed",
    "Grid",
    "Layout",
    "Outcome",
    "TableState",
    "available_cells",
    "bin_box",
    "cell_name",
    "fixture_boxes",
    "load_cell",
    "part_boxes",
    "robots_dir",
    "table_box",
]
