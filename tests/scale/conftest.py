"""One Ray instance on this machine for the scale tests (Ray takes seconds to start), up while
they run and no longer: its daemons take some 4 % of a core even idle, time the rest of the
suite would pay (the scale tests run one after another in one worker, see tests/conftest.py)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="package")
def ray_local():
    """Ray started here with 2 CPUs; its workers import the tests' own callables from ROOT."""
    import ray

    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield ray
    ray.shutdown()
