"""Q-learning options: validated with the library's parameter names; one epsilon schedule; the
recommended options and sizes of a run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.layout import Layout
from lvibra.errors import ParameterError
from lvibra.learning.modes import QInit
from lvibra.learning.tabular.config import (
    PAPER_DEFAULTS,
    TIME_DEFAULTS,
    QConfig,
    config_for,
    default_envs,
    default_episodes,
)


def test_config_is_validated():
    with pytest.raises(ParameterError, match=r"^gamma = 1\.5 must be in \[0, 1\]$") as info:
        QConfig(gamma=1.5)
    assert info.value.parameter == "gamma"
    with pytest.raises(ParameterError, match=r"^q_init 'ones' is unknown; use one of: zero, bound$"):
        QConfig(q_init="ones")
    with pytest.raises(ParameterError, match=r"^envs = 0 must be in \[1, 1048576\] \(parallel episodes\)$"):
        QConfig(envs=0)
    with pytest.raises(ParameterError, match=r"^episodes = 0 must be in \[1, 10,000,000,000\]$"):
        QConfig(episodes=0)


def test_q_init_takes_the_enum_or_its_string():
    assert QConfig(q_init="bound").q_init is QInit.BOUND
    assert QConfig(q_init=QInit.BOUND) == QConfig(q_init="bound")
    assert json.loads(QConfig(q_init="bound").to_json())["q_init"] == "bound"


def test_epsilon_schedule_on_ids_and_arrays():
    config = QConfig(epsilon=0.2, epsilon_decay=0.99, epsilon_decay_every=10)
    assert config.epsilon_at(0) == 0.2 and config.epsilon_at(9) == 0.2
    assert config.epsilon_at(25) == 0.2 * 0.99**2
    ids = np.array([0, 9, 10, 25, 1000])
    # numpy's power and Python's may differ in the last bit; each trainer keeps its own, as
    # v0.1.0 did, so that runs stay bit for bit the same.
    np.testing.assert_allclose(config.epsilon_at(ids), [config.epsilon_at(int(i)) for i in ids], rtol=1e-15, atol=0)


def test_step_limit_has_one_owner():
    layout = Layout(2, 2)
    assert QConfig().step_limit(layout) == layout.step_limit == 50
    assert QConfig(max_steps=7).step_limit(layout) == 7


def test_recommended_options_and_sizes():
    assert config_for("time") == QConfig(**TIME_DEFAULTS)
    assert config_for("paper", seed=None, episodes=10) == QConfig(**PAPER_DEFAULTS, episodes=10)
    assert default_episodes(1536) == 50_000 and default_episodes(10**6) == 20 * 10**6
    assert default_envs(100_000) == 256 and default_envs(100_001) == 4096
    sized = config_for("time", states=2_883_584)
    assert (sized.episodes, sized.envs) == (20 * 2_883_584, 4096)
    assert config_for("time", states=1536, episodes=7, envs=None).episodes == 7
    with pytest.raises(ParameterError, match=r"^reward 'money' is unknown; use one of: time, paper$"):
        config_for("money")
    with pytest.raises(ParameterError, match=r"\['speed'\] are not Q-learning options"):
        config_for("time", speed=3)


def test_seed_and_parallel_episodes_are_bounded():
    import pytest

    from lvibra.errors import ParameterError
    from lvibra.learning.tabular.config import MAX_ENVS, QConfig

    with pytest.raises(ParameterError, match="seed = -1 must be >= 0"):
        QConfig(seed=-1)
    with pytest.raises(ParameterError, match=rf"envs = {MAX_ENVS + 1} must be in \[1, {MAX_ENVS}\]"):
        QConfig(envs=MAX_ENVS + 1)
    QConfig(envs=MAX_ENVS, seed=0)


def test_the_table_size_is_checked_before_anything_is_allocated():
    import time

    import pytest

    from lvibra.cell.layout import Layout
    from lvibra.errors import LvibraError
    from lvibra.learning.tables import all_configs

    t0 = time.perf_counter()
    with pytest.raises(LvibraError, match="4,294,967,296 configurations .* more than the 60,000,000"):
        all_configs(Layout(4, 4))  # 4^16 codes would take 34 GB
    assert time.perf_counter() - t0 < 1.0
