"""Cell files with several arms ([[arms]]): parsing, per-arm cells, errors naming the arm."""

from __future__ import annotations

import math
import tomllib

import pytest

from lvibra.cell.shared import (
    SharedCellSpec,
    is_shared_cell,
    load_any_cell,
    load_shared_cell,
)
from lvibra.cell.spec import CellSpec, load_cell, robots_dir
from lvibra.errors import CellSpecError


def panda2() -> dict:
    return tomllib.loads((robots_dir() / "panda2.toml").read_text())


def test_panda2_is_two_pandas_sharing_one_grid():
    spec = load_shared_cell("panda2")
    assert spec.arm_names == ("west", "east")
    assert (spec.grid.rows, spec.grid.cols) == (3, 3)
    west, east = spec.arm_cells
    assert isinstance(west, CellSpec) and west.name == "panda2.west"
    assert west.grid == east.grid and west.table == east.table
    # Opposite long sides of the table: the bases face each other across its x extent.
    assert west.robot.base_pose[0] < -spec.table.size[0] / 2 < spec.table.size[0] / 2 < east.robot.base_pose[0]
    assert spec.table.size[1] > spec.table.size[0]
    assert math.isclose(east.robot.base_pose[5], math.pi) and math.isclose(east.motion.tool_yaw, math.pi)
    # Each arm's fixtures hold the other's pack bin.
    assert west.other_bins == (("east", east.pack),) and east.other_bins == (("west", west.pack),)
    assert is_shared_cell("panda2") and not is_shared_cell("panda")
    assert isinstance(load_any_cell("panda2"), SharedCellSpec) and isinstance(load_any_cell("ur5"), CellSpec)


def test_single_arm_data_and_digest_do_not_know_about_arms():
    spec = load_cell("panda")
    assert "other_bins" not in spec.to_dict()
    assert spec.digest() == CellSpec.from_dict(tomllib.loads((robots_dir() / "panda.toml").read_text())).digest()


def test_grid_override_applies_to_every_arm():
    spec = load_shared_cell("panda2", rows=2, cols=2)
    assert all((c.grid.rows, c.grid.cols) == (2, 2) for c in spec.arm_cells)


def test_each_command_family_is_told_which_loader_reads_which_file():
    with pytest.raises(CellSpecError, match=r"panda2\.toml: lists several arms \(\[\[arms\]\]\); every lvibra command but sweep takes it"):
        load_cell("panda2")
    with pytest.raises(CellSpecError, match=r"panda\.toml: has one arm \(no \[\[arms\]\]\); read it with lvibra\.load_cell"):
        load_shared_cell("panda")


def _damaged(mutate) -> dict:
    data = panda2()
    mutate(data)
    return data


@pytest.mark.parametrize(
    "mutate, field, message",
    [
        (lambda d: d["arms"][1]["robot"].__setitem__("home", [0.0] * 6 + [99.0]), "arms[1].robot.home[6]",
         r"arms\[1\]\.robot\.home"),
        (lambda d: d["arms"][0]["pack"].__setitem__("place_depth", -1.0), "arms[0].pack.place_depth",
         r"arms\[0\]\.pack\.place_depth = -1"),
        (lambda d: d["arms"][1].__setitem__("name", "west"), "arms[1].name", r"'west' is used twice"),
        (lambda d: d["arms"][1].__setitem__("name", "two words"), "arms[1].name", r"letters, digits"),
        (lambda d: d["arms"][0].__setitem__("grid", {}), "arms[0].grid", r"unknown key arms\[0\]\.grid; allowed in an \[\[arms\]\] entry"),
        (lambda d: d.__setitem__("robot", {}), "robot", r"unknown key 'robot' at the top level .*belongs to each \[\[arms\]\] entry"),
        (lambda d: d.__setitem__("arms", d["arms"][:1]), "arms", r"arms lists 1 arm\(s\); a shared cell has 2 to 4"),
        (lambda d: d.__setitem__("arms", {"name": "x"}), "arms", r"array of tables"),
        (lambda d: d["arms"][0].pop("limits"), "arms[0].limits", r"missing section \[arms\.limits\] of arms\[0\]"),
        (lambda d: d["arms"][1].__setitem__("tool_yaw", 90.0), "arms[1].tool_yaw", r"arms\[1\]\.tool_yaw = 90"),
        (lambda d: d["grid"].__setitem__("pitch", -0.1), "grid.pitch", r"grid\.pitch = -0\.1"),
    ],
)
def test_a_bad_field_is_named_as_the_shared_file_writes_it(mutate, field, message):
    with pytest.raises(CellSpecError, match=message) as caught:
        SharedCellSpec.from_dict(_damaged(mutate), source="two.toml")
    assert caught.value.field == field
    assert str(caught.value).startswith("two.toml: ")
    assert "\n" not in str(caught.value) and len(str(caught.value)) < 300
