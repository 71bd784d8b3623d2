"""Cell descriptions: the validated cell file, the grid geometry and the table state."""

from lvibra.cell.grid import HOME, PACK, Grid, cell_name
from lvibra.cell.spec import CellSpec, available_cells, load_cell, robots_dir
from lvibra.cell.table import Content, TableState, q_table_size

__all__ = [
    "HOME",
    "PACK",
    "CellSpec",
    "Content",
    "Grid",
    "TableState",
    "available_cells",
    "cell_name",
    "load_cell",
    "q_table_size",
    "robots_dir",
]
