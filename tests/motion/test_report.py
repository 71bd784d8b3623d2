"""cell show's location report: forward kinematics of every location's joints."""

from __future__ import annotations

import numpy as np

from lvibra.cell.spec import load_cell
from lvibra.motion.report import location_status
from tests.conftest import robot_for


def test_every_location_is_reached_within_1_mm_and_0_01_rad(panda_model):
    spec = load_cell("panda")
    report = location_status(spec, panda_model, robot_for("panda", 2, 2))
    assert [r.name for r in report] == list(panda_model.locations)
    assert report[0].given and not any(r.given for r in report[1:])
    for r in report[1:]:
        assert r.position_error_m <= 1e-3 and r.rotation_error_rad <= 0.01, r
    # The report is FK against the target: an independent FK of the pack joints agrees.
    robot = robot_for("panda", 2, 2)
    pack = robot.tool_pose(panda_model.location_q[-1]).translation
    assert np.linalg.norm(pack - np.array(spec.pack.position)) == report[-1].position_error_m
