"""The rgb_array render: a top view whose pixels say what each cell holds and where the arm is."""

from __future__ import annotations

import numpy as np

from lvibra.cell.spec import load_cell
from lvibra.cell.table import Content, TableState
from lvibra.envs.assembly_cell import AssemblyCellEnv
from lvibra.envs.top_view import ARM_RGB, CONTENT_RGB, PACK_RGB, TABLE_RGB, TopView


def _at(image: np.ndarray, view: TopView, x: float, y: float) -> tuple[int, ...]:
    return tuple(int(v) for v in image[view.pixel(x, y)])


def test_each_cell_shows_its_content_and_the_arm_follows_the_steps(panda_model):
    env = AssemblyCellEnv(model=panda_model, render_mode="rgb_array")
    env.reset(options={"table": "PT,T;P,*"})
    view, xy = env.top_view, panda_model.location_xyz
    layout = panda_model.layout
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (*view.background.shape[:2], 3)
    pitch = 0.12
    for cell, content in enumerate((Content.PIECE_TRASH, Content.TRASH, Content.PIECE, Content.EMPTY)):
        x, y = xy[layout.location_of(cell), :2]
        for dx, dy in ((0.0, 0.0), (0.3 * pitch, 0.3 * pitch), (-0.3 * pitch, 0.3 * pitch)):
            assert _at(image, view, x + dx, y + dy) == CONTENT_RGB[content], (cell, dx, dy)
        assert _at(image, view, x + 0.5 * pitch, y) == TABLE_RGB  # the gap between cells
    assert _at(image, view, *xy[layout.home_location, :2]) == ARM_RGB
    assert len(set(CONTENT_RGB.values())) == 4 and ARM_RGB not in CONTENT_RGB.values()

    env.step(2)  # moveTo c2
    image = env.render()
    c2 = xy[layout.location_of(2), :2]
    assert _at(image, view, *c2) == ARM_RGB and _at(image, view, c2[0] + 0.3 * pitch, c2[1]) == CONTENT_RGB[Content.PIECE]
    assert _at(image, view, *xy[layout.home_location, :2]) != ARM_RGB  # the arm has left home
    env.step(4)  # assemble: the piece is packed, the arm is at pack
    image = env.render()
    assert _at(image, view, c2[0] + 0.3 * pitch, c2[1]) == CONTENT_RGB[Content.EMPTY]
    pack = xy[layout.pack_location, :2]
    assert _at(image, view, *pack) == ARM_RGB and _at(image, view, pack[0] + 0.04, pack[1]) == PACK_RGB


def test_the_view_is_deterministic_and_draws_the_cell_files_table(panda_model):
    spec = load_cell("panda", 2, 2)
    view = TopView.of(panda_model, spec)
    table = TableState.parse("P,*;*,PT")
    a, b = view.draw(0, table), TopView.of(panda_model, spec).draw(0, table)
    assert np.array_equal(a, b)
    (x0, y0), (sx, sy) = spec.table.center, spec.table.size
    for x, y in ((x0 - sx / 2 + 0.01, y0 + sy / 2 - 0.01), (x0 + sx / 2 - 0.01, y0 - sy / 2 + 0.01)):
        assert _at(a, view, x, y) == TABLE_RGB  # the table's corners
    assert _at(a, view, x0 + sx / 2 + 0.02, y0) != TABLE_RGB
    built = AssemblyCellEnv(rows=2, cols=2, render_mode="rgb_array")  # loads the cell file itself
    built.reset(options={"table": "P,*;*,PT"})
    assert np.array_equal(built.render(), a)
