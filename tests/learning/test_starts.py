"""Episode starts: the reference loop's one-at-a-time draw is the batched draw of one, state for
state and generator state for generator state, under every start option."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.learning.mdp import paper_mdp, time_mdp
from lvibra.learning.modes import Reward
from lvibra.learning.tabular.config import config_for
from lvibra.learning.tabular.starts import StartSampler

OPTIONS = [
    {},
    {"curriculum": 0.0},
    {"curriculum": 0.5, "random_location": True},
    {"curriculum": 0.0, "random_location": True},
    {"start_table": "P,T;PT,*"},
]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "defaults")
def test_draw_one_is_draw_of_one(panda_model, options):
    mdp = time_mdp(panda_model)
    config = config_for(Reward.TIME, episodes=400, seed=3, **options)
    sampler = StartSampler(mdp, config)
    one, batch = np.random.default_rng(7), np.random.default_rng(7)
    drawn = [sampler.draw_one(one, e) for e in range(config.episodes)]
    expected = [int(sampler.draw(batch, np.array([e]))[0]) for e in range(config.episodes)]
    assert drawn == expected
    assert one.bit_generator.state == batch.bit_generator.state
    if "start_table" not in options:
        assert len(set(drawn)) > 10  # the draws do vary


def test_draw_one_on_the_papers_grid():
    mdp = paper_mdp(2, "table1", 1, 2)
    config = config_for(Reward.PAPER, episodes=300, seed=0)
    sampler = StartSampler(mdp, config)
    one, batch = np.random.default_rng(1), np.random.default_rng(1)
    assert [sampler.draw_one(one, e) for e in range(300)] == [int(sampler.draw(batch, np.array([e]))[0])
                                                              for e in range(300)]
    assert one.bit_generator.state == batch.bit_generator.state
