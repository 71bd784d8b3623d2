"""The learning-curve figure decides itself whether to compare with the exact optimum."""

from __future__ import annotations

import pytest

from lvibra.cell.spec import load_cell
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular import figure
from lvibra.learning.tabular.figure import curve_optimum, plot_curve
from lvibra.learning.tabular.qlearning import train
from lvibra.learning.tabular.train import target_for


@pytest.mark.parametrize("reward", ["time", "paper"])
def test_plot_curve_writes_a_png(panda_model, tmp_path, reward):
    target = target_for(load_cell("panda"), panda_model, reward)
    config = target.config(episodes=3_000, envs=32)
    path = tmp_path / "curve.png"
    plot_curve(path, train(target.mdp, config), config, target)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_exact_optimum_only_for_the_time_reward_on_a_small_mdp(panda_model, monkeypatch):
    spec = load_cell("panda")
    time_target = target_for(spec, panda_model, "time")
    assert (curve_optimum(time_target) == value_iteration(time_target.mdp).v).all()
    assert curve_optimum(target_for(spec, panda_model, "paper")) is None
    monkeypatch.setattr(figure, "EXACT_CURVE_LIMIT", time_target.mdp.n_states * time_target.mdp.n_actions - 1)
    assert curve_optimum(time_target) is None
