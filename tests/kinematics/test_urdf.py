"""Where a cell file's robot files are found, package:// meshes, and continuous joints."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.spec import load_cell, robots_dir
from lvibra.errors import CellSpecError, RobotModelError
from lvibra.kinematics.robot import Robot
from lvibra.kinematics.urdf import CONTINUOUS_RANGE, example_robot_data_dir
from lvibra.motion.cache import cache_key
from tests.conftest import robot_for

ERD_UR = "package://example-robot-data/robots/ur_description/meshes"


def _ur5_cell(folder: Path, robot_lines: str) -> Path:
    """ur5.toml in ``folder`` with its urdf line replaced by ``robot_lines``."""
    text = (robots_dir() / "ur5.toml").read_text()
    text = re.sub(r'^urdf = .*$', robot_lines, text, count=1, flags=re.MULTILINE)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "my_ur5.toml"
    path.write_text(text)
    return path


@pytest.fixture
def own_ur5(tmp_path):
    """A copy of the UR5's URDF whose collision meshes live in a package of our own:
    ``robot/ur5.urdf`` naming ``package://ur_copy/meshes/...``, the meshes under
    ``pkgs/ur_copy``."""
    erd = example_robot_data_dir() / "ur_description"
    text = (erd / "urdf" / "ur5_robot.urdf").read_text()
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "ur5.urdf").write_text(text.replace(ERD_UR, "package://ur_copy/meshes"))
    shutil.copytree(erd / "meshes" / "ur5" / "collision", tmp_path / "pkgs" / "ur_copy" / "meshes" / "ur5" / "collision")
    return tmp_path


def _same_arm(robot: Robot) -> None:
    shipped = robot_for("ur5", 2, 2)
    assert robot.dof == shipped.dof and len(robot.collision_model.geometryObjects) == len(shipped.collision_model.geometryObjects)
    np.testing.assert_allclose(robot.tool_pose(robot.home).homogeneous, shipped.tool_pose(shipped.home).homogeneous, atol=1e-12)


def test_a_urdf_beside_the_cell_file_with_its_own_mesh_package(own_ur5):
    # The cell file one folder down: both paths are relative to it, not to the working directory.
    cell = _ur5_cell(own_ur5 / "cells", 'urdf = "../robot/ur5.urdf"\npackage_dirs = ["../pkgs"]')
    robot = Robot(load_cell(cell))
    assert robot.urdf_path == own_ur5 / "cells" / ".." / "robot" / "ur5.urdf"
    _same_arm(robot)


def test_an_absolute_urdf_and_package_dir(own_ur5):
    cell = _ur5_cell(own_ur5 / "elsewhere", f'urdf = "{own_ur5 / "robot" / "ur5.urdf"}"\npackage_dirs = ["{own_ur5 / "pkgs"}"]')
    _same_arm(Robot(load_cell(cell)))


def test_a_two_arm_file_finds_its_urdf_beside_it(tmp_path):
    erd = example_robot_data_dir() / "panda_description"
    (tmp_path / "panda.urdf").write_text((erd / "urdf" / "panda_collision.urdf").read_text())
    text = (robots_dir() / "panda2.toml").read_text().replace("panda_description/urdf/panda_collision.urdf", "panda.urdf")
    (tmp_path / "two.toml").write_text(text)
    for arm in load_shared_cell(tmp_path / "two.toml").arm_cells:
        assert Robot(arm).urdf_path == tmp_path / "panda.urdf"


def test_a_missing_mesh_package_is_named(own_ur5):
    cell = _ur5_cell(own_ur5 / "cells", 'urdf = "../robot/ur5.urdf"')
    with pytest.raises(CellSpecError, match=r"robot\.urdf = '\.\./robot/ur5\.urdf': Pinocchio cannot load .*ur5\.urdf: .*mesh.*robot\.package_dirs") as info:
        Robot(load_cell(cell))
    assert info.value.field == "robot.urdf"


def test_a_missing_urdf_lists_every_place_tried(tmp_path):
    cell = _ur5_cell(tmp_path, 'urdf = "nope.urdf"')
    with pytest.raises(CellSpecError, match=rf"^{re.escape(str(cell))}: robot\.urdf = 'nope\.urdf' is not a file: tried "
                       rf"{re.escape(str(tmp_path / 'nope.urdf'))} \(beside the cell file\); .*robots/nope\.urdf \(in "
                       r"example-robot-data\); give an absolute path, a path relative to the cell file's folder"):
        Robot(load_cell(cell))
    absolute = _ur5_cell(tmp_path / "b", f'urdf = "{tmp_path / "none.urdf"}"')
    with pytest.raises(CellSpecError, match=r"is not a file: tried .*none\.urdf \(absolute\); give"):
        Robot(load_cell(absolute))


@pytest.mark.parametrize(("dirs", "message"), [
    ('["nowhere"]', r"robot\.package_dirs\[0\] = 'nowhere': .*nowhere does not exist; give folders"),
    ('["my_ur5.toml"]', r"robot\.package_dirs\[0\] = 'my_ur5\.toml': .*my_ur5\.toml is not a folder"),
    ('"pkgs"', r"robot\.package_dirs = 'pkgs' is invalid: expected a list of at most 16 folder paths"),
    ('["pkgs", 3]', r"robot\.package_dirs\[1\] = 3 is invalid: expected a non-empty string"),
])
def test_a_bad_package_dir_is_named(tmp_path, dirs, message):
    cell = _ur5_cell(tmp_path, f'urdf = "ur_description/urdf/ur5_robot.urdf"\npackage_dirs = {dirs}')
    with pytest.raises(CellSpecError, match=message):
        Robot(load_cell(cell))


def test_package_dirs_left_out_keeps_the_digest():
    # A field added later must not change a shipped cell's digest (its policy files stay valid).
    spec = load_cell("ur5")
    assert "package_dirs" not in spec.to_dict()["robot"]


TWO_JOINTS = """<robot name="two">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <link name="hand"><collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.03"/></geometry></collision></link>
  <joint name="turn" type="{kind}"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>{limit}</joint>
  <joint name="bend" type="revolute"><parent link="arm"/><child link="hand"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="2.0"/></joint>
</robot>
"""


def _two_joint_cell(tmp_path: Path, kind: str, limit: str) -> Path:
    (tmp_path / "two.urdf").write_text(TWO_JOINTS.format(kind=kind, limit=limit))
    text = (robots_dir() / "ur5.toml").read_text()
    text = re.sub(r"\[robot\].*?\n\[limits\].*?\n\[table\]", """[robot]
urdf = "two.urdf"
tool_frame = "hand"
base_pose = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
home = [0.0, 0.5]

[limits]
acceleration = [10.0, 10.0]
jerk = [200.0, 200.0]

[table]""", text, flags=re.DOTALL)
    (tmp_path / "two.toml").write_text(text)
    return tmp_path / "two.toml"


def test_a_continuous_joint_is_a_revolute_one_over_two_turns(tmp_path):
    robot = Robot(load_cell(_two_joint_cell(tmp_path, "continuous", '<limit effort="1" velocity="1.5"/>')))
    assert robot.dof == 2 and robot.joint_names == ["turn", "bend"]
    assert (robot.limits.lower[0], robot.limits.upper[0]) == CONTINUOUS_RANGE == (-2 * math.pi, 2 * math.pi)
    assert robot.limits.velocity.tolist() == [1.5, 2.0]  # the URDF's velocity is kept
    # The angle is the joint's rotation, as for a revolute joint: a quarter turn puts the hand on +y.
    xyz = robot.tool_pose(np.array([math.pi / 2, 0.0])).translation
    np.testing.assert_allclose(xyz, [0.0, 0.4, 0.1], atol=1e-12)


def test_a_continuous_joint_without_a_velocity_asks_for_limits_velocity(tmp_path):
    with pytest.raises(RobotModelError, match=r"the URDF gives no velocity limit for some joints .*set limits\.velocity"):
        Robot(load_cell(_two_joint_cell(tmp_path, "continuous", "")))


def test_a_floating_joint_is_rejected_by_name(tmp_path):
    with pytest.raises(RobotModelError, match=r"two\.urdf has joints that are not one number each: turn \(JointModelFreeFlyer\); "
                       r"lvibra takes revolute, continuous and prismatic joints"):
        Robot(load_cell(_two_joint_cell(tmp_path, "floating", "")))


def test_the_motion_cache_key_follows_the_urdf_file(own_ur5):
    cell = _ur5_cell(own_ur5 / "cells", 'urdf = "../robot/ur5.urdf"\npackage_dirs = ["../pkgs"]')
    before = cache_key(load_cell(cell))
    urdf = own_ur5 / "robot" / "ur5.urdf"
    urdf.write_text(urdf.read_text().replace('velocity="3.15"', 'velocity="2.0"', 1))
    assert cache_key(load_cell(cell)) != before  # same cell file, another robot: rebuilt
