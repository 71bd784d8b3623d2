"""Robot: what only the URDF knows (the joint count, the joint limits) is checked when the robot
is loaded, and blamed on the field the user wrote."""

from __future__ import annotations

import tomllib

import pytest

from lvibra.cell.spec import CellSpec, robots_dir
from lvibra.errors import CellSpecError
from lvibra.kinematics.robot import Robot

PANDA_JOINTS = ", ".join(f"panda_joint{i}" for i in range(1, 8))


def panda() -> dict:
    return tomllib.loads((robots_dir() / "panda.toml").read_text())


def load(data: dict) -> Robot:
    return Robot(CellSpec.from_dict(data, source="cell.toml"))


def test_short_home_is_blamed_on_home_with_the_urdf_joint_count():
    data = panda()
    data["robot"]["home"] = data["robot"]["home"][:6]
    with pytest.raises(CellSpecError) as caught:
        load(data)
    assert caught.value.field == "robot.home"
    assert str(caught.value) == (
        f"cell.toml: robot.home has 6 values but panda_collision.urdf has 7 movable joints "
        f"({PANDA_JOINTS}): robot.home must have 7 joint positions"
    )


def test_limits_that_agree_with_home_but_not_the_urdf_are_blamed_once_home_is_right():
    data = panda()
    data["limits"]["acceleration"] = data["limits"]["acceleration"][:6]
    data["limits"]["jerk"] = data["limits"]["jerk"][:6]
    with pytest.raises(CellSpecError, match=r"limits\.acceleration has 6 values but panda_collision\.urdf has 7 movable joints") as caught:
        load(data)
    assert caught.value.field == "limits.acceleration"


@pytest.mark.parametrize("value", [0.05, -0.01, 10.0])
def test_locked_joint_outside_its_urdf_range_is_named_with_the_range(value):
    data = panda()
    data["robot"]["locked_joints"]["panda_finger_joint1"] = value
    with pytest.raises(CellSpecError) as caught:
        load(data)
    assert caught.value.field == "robot.locked_joints.panda_finger_joint1"
    assert str(caught.value) == (
        f"cell.toml: robot.locked_joints.panda_finger_joint1 = {value!r} m is outside "
        "panda_finger_joint1's range [0, 0.04] m in the URDF"
    )


def test_locked_joint_at_its_urdf_bounds_loads():
    for value in (0.0, 0.04):
        data = panda()
        data["robot"]["locked_joints"] = {"panda_finger_joint1": value, "panda_finger_joint2": value}
        assert load(data).dof == 7
