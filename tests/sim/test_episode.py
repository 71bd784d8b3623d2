"""The society runs a task: VIBRA's fixed authority cleans every trash first; L-VIBRA's dynamic
authority with the greedy policy leaves trash that blocks nothing; both finish every piece."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.learning.solve import plan_table
from lvibra.learning.solvers.baselines import greedy_controller
from lvibra.sim.rounds import Rounds
from lvibra.sim.simulator import CellSimulator


@pytest.fixture(scope="module")
def simulator(panda_model):
    return CellSimulator(load_cell("panda"), panda_model)


def run_task(sim, table, authority, policy=None):
    """The society alone: no people come in."""
    return sim.run(table, authority, policy, humans_per_min=0.0)


def first_work_indices(result):
    kinds = [a["action"] for a in result.actions if a["action"] != "move"]
    return kinds


@pytest.mark.parametrize("text", ["P,T;PT,*", "T,P;T,PT", "PT,PT;T,P"])
def test_fixed_authority_cleans_all_trash_before_assembling(simulator, text):
    table = TableState.parse(text)
    result = run_task(simulator, table, "fixed")
    assert result.done and result.table.done
    kinds = first_work_indices(result)
    dirty = sum(c in (2, 3) for c in table.cells)
    assert kinds[:dirty] == ["clean"] * dirty and "clean" not in kinds[dirty:]
    assert not any(c == 2 for c in result.table.cells)  # no trash left
    # The arm only ever moved under one holder at a time: holdings do not overlap.
    holdings = result.timeline.holdings()
    assert all(a[2] <= b[1] + 1e-9 for a, b in itertools.pairwise(holdings))


@pytest.mark.parametrize("text", ["P,T;PT,*", "T,P;T,PT", "PT,PT;T,P"])
def test_dynamic_authority_with_greedy_leaves_lone_trash_and_matches_the_greedy_plan(simulator, panda_model, text):
    table = TableState.parse(text)
    result = run_task(simulator, table, "dynamic", greedy_controller(panda_model))
    assert result.done
    cleaned = [a["cell"] for a in result.actions if a["action"] == "clean"]
    assert all(table.cells[int(c[1:])] == 3 for c in cleaned)  # only pieces that needed it
    greedy = plan_table(load_cell("panda"), panda_model, table, "greedy")
    assert result.total_s == pytest.approx(greedy.total_s, abs=1e-9)
    fixed = run_task(simulator, table, "fixed")
    assert result.total_s <= fixed.total_s + 1e-9


def test_fixed_authority_matches_the_fixed_plan(simulator, panda_model):
    table = TableState.parse("PT,T;P,PT")
    result = run_task(simulator, table, "fixed")
    fixed = plan_table(load_cell("panda"), panda_model, table, "fixed")
    assert result.total_s == pytest.approx(fixed.total_s, abs=1e-9)
    assert result.packed == (3,) and result.preemptions == 0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["ssm", "stop"])
def test_a_stopped_arm_skipping_its_quiet_ticks_changes_nothing(panda_model, monkeypatch, mode):
    """Rounds.still lets a held arm jump over ticks at which nothing can happen; run tick by
    tick instead, seeded episodes with people give the same results, timelines and
    trajectories bit for bit."""
    spec = load_cell("panda")
    sim = CellSimulator(dataclasses.replace(spec, safety=dataclasses.replace(spec.safety, mode=mode)), panda_model)
    tables = [TableState.random(2, 2, np.random.default_rng(seed)) for seed in range(4)]

    def runs():
        out = []
        for seed, table in enumerate(tables):
            result = sim.run(table, "fixed", humans_per_min=12.0, seed=seed)
            out.append((result.to_json(), result.timeline.to_dict(), result.trajectory().q.tobytes()))
        return out

    skipped: list[int] = []
    still = Rounds.still
    monkeypatch.setattr(Rounds, "still", lambda self, arm, k: skipped.append(still(self, arm, k)) or skipped[-1])
    skipping = runs()
    assert sum(skipped) > 100  # ticks jumped over
    monkeypatch.setattr(Rounds, "still", lambda self, arm, k: 0)
    assert runs() == skipping
