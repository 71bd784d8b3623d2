"""Cell files: the shipped ones load, every kind of bad field gets its own clear message."""

from __future__ import annotations

import copy
import tomllib

import pytest

from lvibra.cell.grid import Grid
from lvibra.cell.spec import CellSpec, available_cells, load_cell, robots_dir
from lvibra.errors import CellSpecError, ParameterError, UnreachablePoseError
from lvibra.kinematics.robot import Robot
from lvibra.motion.build import build_motion_model


def raw(cell: str = "panda") -> dict:
    return tomllib.loads((robots_dir() / f"{cell}.toml").read_text())


def test_shipped_cells_load_with_their_grid():
    assert available_cells()[0] == "panda"
    assert set(available_cells()) >= {"panda", "ur5"}
    panda = load_cell("panda")
    assert panda.robot.tool_frame == "panda_hand_tcp"
    assert (panda.grid.rows, panda.grid.cols) == (2, 2)
    assert len(panda.limits.jerk) == 7
    ur5 = load_cell("ur5", rows=3, cols=3)
    assert ur5.robot.tool_frame == "tool0" and ur5.n_cells == 9


def test_grid_centres_follow_row_major_naming():
    spec = load_cell("panda", rows=2, cols=3)
    grid = Grid.from_spec(spec)
    pitch = spec.grid.pitch
    # c{row*cols+col}: c1 is one pitch along +y from c0, c3 one pitch along +x.
    assert grid.centers[1] - grid.centers[0] == pytest.approx([0, pitch, 0])
    assert grid.centers[3] - grid.centers[0] == pytest.approx([pitch, 0, 0])
    assert grid.centers.mean(axis=0)[:2] == pytest.approx(spec.grid.center)
    assert grid.locations == ["home", "c0", "c1", "c2", "c3", "c4", "c5", "pack"]


def bad(mutate) -> dict:
    data = copy.deepcopy(raw())
    mutate(data)
    return data


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.update(colour="red"), r"unknown key 'colour' at the top level; allowed: name, robot"),
        (lambda d: d["grid"].update(spacing=0.1), r"unknown key grid\.spacing; allowed in \[grid\]: rows, cols, pitch"),
        (lambda d: d["grid"].update(rows="two"), r"grid\.rows = 'two' is invalid: expected an integer in \[1, 8\]"),
        (lambda d: d["grid"].update(rows=2.5), r"grid\.rows = 2\.5 is invalid: expected an integer"),
        (lambda d: d["table"].update(size=[-0.6, 0.8]), r"table\.size\[0\] = -0\.6 is invalid: expected a number > 0 \[m\], at most 10 \[m\]$"),
        (lambda d: d["table"].update(size=[0.6]), r"table\.size = \[0\.6\] is invalid: expected a list of 2 numbers > 0 \[m\]"),
        (lambda d: d["motion"].update(grasp_dwell=-1), r"motion\.grasp_dwell = -1 is invalid: expected a number in \[0, 60\] \[s\]$"),
        (lambda d: d["grid"].update(rows=6), r"the grid does not fit the table: grid\.rows = 6 at grid\.pitch = 0\.12 m spans x in \[0\.175, 0\.825\] m but table spans \[0\.250, 0\.850\] m"),
        (lambda d: d["limits"].update(jerk=[1.0] * 6), r"limits\.jerk has 6 values but robot\.home has 7 joints"),
        (lambda d: d["motion"].update(grasp_height=0.2), r"motion\.grasp_height = 0\.2 m must be below motion\.approach_height = 0\.15 m"),
        (lambda d: d.pop("safety"), r"missing section \[safety\]"),
        (lambda d: d["robot"].pop("tool_frame"), r"missing required key robot\.tool_frame"),
        (lambda d: d["limits"].update(acceleration=[0.0] * 7), r"limits\.acceleration\[0\] = 0\.0 is invalid: expected a number in \[0\.1, 1000\] \[rad/s\^2\]$"),
        (lambda d: d["clean"].update(amplitude=0.1), r"clean\.amplitude = 0\.1 m must be at most half of grid\.pitch"),
        (lambda d: d["pack"].update(place_depth=0.2), r"pack\.position z - pack\.place_depth = 0\.050 m must be above the bin top"),
        (lambda d: d["safety"].update(human_speed=True), r"safety\.human_speed = True is invalid: expected a number > 0 \[m/s\], at most 10 \[m/s\]$"),
        (lambda d: d["safety"].update(control_tick=0.0105), r"safety\.control_tick = 0\.0105 s must be a whole multiple of motion\.period"),
        (lambda d: d["safety"].update(control_tick=0.2), r"safety\.control_tick = 0\.2 s is longer than safety\.reaction_time = 0\.1 s"),
        (lambda d: d["humans"].update(remove=0.5), r"humans\.place_P \+ place_T \+ place_PT \+ remove = 1\.3; the probabilities must add up to 1"),
        (lambda d: d["motion"].update(period=1e-6), r"motion\.period = 1e-06 is invalid: expected a number in \[0\.0001, 0\.1\] \[s\] \(default 0\.001 s\)"),
        (lambda d: d["motion"].update(period=0.5), r"motion\.period = 0\.5 is invalid: expected a number in \[0\.0001, 0\.1\] \[s\]"),
        (lambda d: d["humans"].update(place_T=1.5), r"humans\.place_T = 1\.5 is invalid: expected a probability in \[0, 1\]"),
        (lambda d: d["humans"].update(rate_per_min=-2), r"humans\.rate_per_min = -2 is invalid: expected a number in \[0, 600\] \[1/min\]$"),
        (lambda d: d["humans"].update(crowd=3), r"unknown key humans\.crowd"),
    ],
)
def test_bad_field_is_named_with_value_and_what_is_allowed(mutate, message):
    with pytest.raises(CellSpecError, match=message):
        CellSpec.from_dict(bad(mutate), source="cell.toml")


def test_error_names_the_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("name = 'x'\n[grid]\nrows = 'a'\n")
    with pytest.raises(CellSpecError, match=r"mine\.toml: missing section \[robot\]"):
        load_cell(path)
    path.write_text("name = [")
    with pytest.raises(CellSpecError, match=r"mine\.toml: not valid TOML"):
        load_cell(path)
    with pytest.raises(CellSpecError, match=r"unknown cell 'kuka'; shipped cells: panda, panda2, panda2_dense, panda3, panda_dense, ur5, xarm7"):
        load_cell("kuka")


def test_grid_override_is_validated():
    # The library names its own parameter; the CLI maps it to --rows.
    with pytest.raises(ParameterError, match=r"^rows = 0 is invalid: expected an integer in \[1, 8\]") as caught:
        load_cell("panda", rows=0)
    assert caught.value.parameter == "rows"
    with pytest.raises(CellSpecError, match=r"the grid does not fit the table: grid\.cols = 8"):
        load_cell("panda", cols=8)


def test_unknown_tool_frame_and_urdf_are_named():
    data = bad(lambda d: d["robot"].update(tool_frame="flange"))
    with pytest.raises(CellSpecError, match=r"robot\.tool_frame = 'flange' is not a frame of panda_collision\.urdf; its links: .*panda_hand_tcp"):
        Robot(CellSpec.from_dict(data))
    data = bad(lambda d: d["robot"].update(urdf="panda_description/urdf/nope.urdf"))
    with pytest.raises(CellSpecError, match=r"robot\.urdf = 'panda_description/urdf/nope\.urdf' is not a file"):
        Robot(CellSpec.from_dict(data))
    data = bad(lambda d: d["robot"].update(home=[0.0] * 7))
    with pytest.raises(CellSpecError, match=r"robot\.home\[3\] = 0\.0 rad is outside panda_joint4's range"):
        Robot(CellSpec.from_dict(data))


def test_unreachable_pack_pose_names_location_field_and_residual(tmp_path):
    data = bad(lambda d: d["pack"].update(position=[1.6, 0.0, 0.4]))
    spec = CellSpec.from_dict(data, source="far.toml")
    with pytest.raises(
        UnreachablePoseError,
        match=r"location 'pack' \(set by pack\.position\) at \[1\.600, 0\.000, 0\.400\] m is "
        r"unreachable: best residual \d+\.\d mm and \d\.\d{3} rad after \d+ iterations",
    ) as info:
        build_motion_model(spec, cache_dir=tmp_path)
    assert info.value.position_error_m > 0.5  # the Panda reaches about 0.855 m


def test_digest_follows_motion_values_not_simulation_ones():
    base = CellSpec.from_dict(raw()).digest()
    for section, key, value in (("humans", "rate_per_min", 9.0), ("safety", "control_tick", 0.02),
                                ("safety", "human_speed", 2.0)):
        data = copy.deepcopy(raw())
        data[section][key] = value
        assert CellSpec.from_dict(data).digest() == base, (section, key)
    data = copy.deepcopy(raw())
    data["motion"]["grasp_dwell"] = 0.31
    assert CellSpec.from_dict(data).digest() != base


def test_humans_section_is_optional():
    data = copy.deepcopy(raw())
    data.pop("humans")
    spec = CellSpec.from_dict(data)
    assert spec.humans.rate_per_min == 0.0 and sum(spec.humans.deeds.values()) == pytest.approx(1.0)
