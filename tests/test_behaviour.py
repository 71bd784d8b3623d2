"""The restructured package behaves as v0.1.0 did: same actions, same durations (to 1e-6 s).

``tests/data/behaviour_v0_1_0.json`` holds what the v0.1.0 CLI printed (``plan --json`` with
every solver, ``simulate --json`` without people and with people, ``paper table1 --json`` and
``cell export-model``) for panda 2x2 and 3x3 and ur5 2x2 tables; each test recomputes a part
through the library and compares.

Since then the simulation's default safety mode slows the arm and restarts it on its own
(speed and separation monitoring); v0.1.0's stop-and-hold is ``[safety] mode = "stop"``, and the
simulations with people are compared in that mode. The UR5's T_s went from 0.3 s to 0.42 s (a
stop under its own limits takes up to v/a + 2a/j = 0.42 s). One fix since: v0.1.0 cleaned a cell twice when a brake brought the wipe's last step to rest
exactly at its end (the step's effect was dropped). The two simulations with people where that
happened (``PT,T;P,*`` seed 2, fixed and dynamic) hold the fixed result: the same actions but
the repeated clean, 1.453 s and 1.761 s sooner.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.learning.paper import reproduce_table1
from lvibra.learning.solve import plan_table
from lvibra.learning.solvers.baselines import greedy_controller
from lvibra.sim.simulator import CellSimulator
from tests.conftest import model_for

GOLDEN = json.loads((Path(__file__).parent / "data" / "behaviour_v0_1_0.json").read_text())
TOLERANCE_S = 1e-6
UR5_STOPPING_TIME = 0.42
"""robots/ur5.toml's T_s since v0.1.0's 0.3 s, which some of its own brakes outlasted."""


def _close(a, b, path=""):
    """Recursive comparison: floats to 1e-6, everything else exactly."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in b:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(b, float) and not isinstance(b, bool):
        assert a == pytest.approx(b, abs=TOLERANCE_S, rel=0), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def _setup(case):
    spec = load_cell(case["cell"], case["rows"], case["cols"])
    return spec, model_for(case["cell"], case["rows"], case["cols"]), TableState.parse(case["table"])


def _json(data):
    return json.loads(json.dumps(data))


@pytest.mark.parametrize("case", GOLDEN["plan"], ids=lambda c: f"{c['cell']}{c['rows']}x{c['cols']}-{c['table']}-{c['solver']}")
def test_plans_are_unchanged(case):
    spec, model, table = _setup(case)
    _close(_json(plan_table(spec, model, table, case["solver"]).to_dict()), case["out"])


def _as_v0_1_0(summary: dict) -> dict:
    """A ``simulate --json`` summary without what came after v0.1.0: the collision agent's
    ``slowed_s``, ``stopped_s`` and ``restarts``, and the safety mode and restart rule in ``ssm``."""
    out = {k: v for k, v in summary.items() if k not in ("slowed_s", "stopped_s", "restarts")}
    out["ssm"] = {k: v for k, v in summary["ssm"].items() if k not in ("mode", "restart_margin", "restart_delay")}
    return out


@pytest.mark.parametrize("case", GOLDEN["simulate"], ids=lambda c: f"{c['cell']}{c['rows']}x{c['cols']}-{c['table']}-{c['authority']}")
def test_simulations_without_people_are_unchanged(case):
    spec, model, table = _setup(case)
    policy = greedy_controller(model) if case["authority"] == "dynamic" else None
    result = _json(CellSimulator(spec, model).run(table, case["authority"], policy, 0.0, 0, 600.0).to_json())
    assert (result["slowed_s"], result["stopped_s"], result["restarts"]) == (0.0, 0.0, 0)
    expected = case["out"]
    if case["cell"] == "ur5":  # its T_s is now what a stop under its own limits takes
        expected = dict(expected, ssm=dict(expected["ssm"], T_s=UR5_STOPPING_TIME))
    _close(_as_v0_1_0(result), expected)


@pytest.mark.parametrize("case", GOLDEN["simulate_people"][::3], ids=lambda c: f"{c['table']}-seed{c['seed']}-{c['authority']}")
def test_simulations_with_people_stop_and_hold_as_they_did(case):
    """v0.1.0 stopped the arm and held it until the person had gone: ``[safety] mode = "stop"``."""
    case = dict(case, cell="panda", rows=2, cols=2)
    spec, model, table = _setup(case)
    spec = dataclasses.replace(spec, safety=dataclasses.replace(spec.safety, mode="stop"))
    policy = greedy_controller(model) if case["authority"] == "dynamic" else None
    result = _json(CellSimulator(spec, model).run(table, case["authority"], policy, 12.0, case["seed"], 600.0).to_json())
    assert result["slowed_s"] == 0.0 and result["restarts"] == 0
    _close(_as_v0_1_0(result), case["out"])


@pytest.mark.parametrize("key", sorted(GOLDEN["export_model"]))
def test_exported_motion_models_are_unchanged(key):
    cell, rows, cols = {"panda2": ("panda", 2, 2), "panda3": ("panda", 3, 3), "ur52": ("ur5", 2, 2)}[key]
    _close(_json(model_for(cell, rows, cols).to_export_dict()), GOLDEN["export_model"][key])


@pytest.mark.slow
def test_table1_is_unchanged():
    result = reproduce_table1(episodes=GOLDEN["table1"]["episodes"])
    _close(_json(result.to_dict()), GOLDEN["table1"])


def test_golden_file_covers_every_solver_and_authority():
    assert {c["solver"] for c in GOLDEN["plan"]} == {"exact", "greedy", "fixed"}
    assert {c["authority"] for c in GOLDEN["simulate"]} == {"fixed", "dynamic"}
    assert all(np.isfinite(c["out"]["total_s"]) for c in GOLDEN["plan"])


def test_a_policy_trained_as_v0_1_0_plans_as_it_did(tmp_path):
    """``lvibra train --seed 3`` with its defaults, then ``plan --solver policy``."""
    from lvibra.learning.tabular.train import target_for, train_policy

    spec = load_cell("panda")
    model = model_for("panda", 2, 2)
    target = target_for(spec, model, "time")
    train_policy(target, target.config(seed=3), tmp_path / "p.npz")
    for case in GOLDEN["policy"]:
        plan = plan_table(spec, model, TableState.parse(case["table"]), "policy", tmp_path / "p.npz")
        _close(_json(plan.to_dict()), case["out"])
