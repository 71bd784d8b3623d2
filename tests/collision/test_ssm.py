"""The S_p formula of speed-and-separation monitoring (ISO/TS 15066)."""

from __future__ import annotations

import pytest

from lvibra.cell.spec import load_cell
from lvibra.collision.ssm import protective_separation_distance


def test_protective_separation_distance_formula():
    s = load_cell("panda").safety
    # 1.6 (0.1 + 0.3) + 0.5 * 0.1 + 0.2 + 0.1 + 0.05 + 0.01, by hand
    assert protective_separation_distance(s, robot_speed=0.5, stopping_distance=0.2) == pytest.approx(1.05)

