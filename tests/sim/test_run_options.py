"""CellSimulator.run's options are checked before anything runs, by the same code a front end calls."""

from __future__ import annotations

import math

import pytest

from lvibra.errors import ParameterError
from lvibra.sim.simulator import check_run


@pytest.mark.parametrize(
    ("authority", "policy", "rate", "limit", "parameter"),
    [
        ("dynamic", None, 0.0, 1.0, "policy"),
        ("fixed", object(), 0.0, 1.0, "policy"),
        ("fixed", None, -1.0, 1.0, "humans_per_min"),
        ("fixed", None, math.nan, 1.0, "humans_per_min"),
        ("fixed", None, 0.0, 0.0, "time_limit_s"),
        ("fixed", None, 0.0, math.nan, "time_limit_s"),
        ("random", None, 0.0, 1.0, "authority"),
        ("fixed", None, math.inf, 1.0, "humans_per_min"),
        ("fixed", None, 0.0, math.inf, "time_limit_s"),
    ],
)
def test_bad_options_name_their_parameter(authority, policy, rate, limit, parameter):
    with pytest.raises(ParameterError) as caught:
        check_run(authority, policy, rate, limit)
    assert caught.value.parameter == parameter


def test_good_options_pass():
    check_run("fixed", None, None, 600.0)
    check_run("dynamic", lambda location, table: 0, 12.0, 1.0)


def test_a_negative_seed_is_refused():
    with pytest.raises(ParameterError, match="seed = -1 must be >= 0"):
        check_run("fixed", None, 0.0, 1.0, seed=-1)
