"""Two arms in the simulated cell: 16 seeded episodes on panda2 with a 3x2 grid, half of them
with people coming in. The arms never touch at any 1 ms sample (the distance computed here
from Pinocchio's geometry placements as capsules, not by the simulator's python-fcl), no cell
is ever held by both arms (rebuilt from the actions), every piece is accounted for, each arm
keeps S_p from the people (the single-arm audit, per arm), and without people the simulation
takes exactly the time the game's plan says."""

from __future__ import annotations

import itertools
import multiprocessing
from types import SimpleNamespace

import numpy as np
import pytest

import lvibra.sim.episode as team_module
from lvibra.audit.arms import arm_distances
from lvibra.audit.episode import pieces, pieces_added_by_people
from lvibra.audit.separation import audit
from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import TableState
from lvibra.learning.solvers.team_plan import fixed, greedy
from lvibra.sim.cell_scene import CellScene
from lvibra.sim.game import simulate_team
from lvibra.task.play import run
from tests.conftest import team_for
from tests.limits import assert_within_limits

pytestmark = pytest.mark.slow  # audited two-arm episodes with people

EPISODES = 16
"""The suite's sample (``python bench/two_arm_safety.py`` runs more)."""
RATE = 6.0
"""People per minute in the episodes with people (every other one)."""
RULES = {"greedy": greedy, "fixed": fixed}
ROWS, COLS = 3, 2
"""The grid: three rows across the table between the arms, so that each has a row of its own
and they work side by side (about a quarter of greedy's time; on 2x2 they never move at the
same time); cheaper to build than panda2's default 3x3."""


@pytest.fixture(scope="module")
def scene() -> CellScene:
    return CellScene.of_team(load_shared_cell("panda2", ROWS, COLS), team_for(ROWS, COLS))


def _table(seed: int) -> TableState:
    rng = np.random.default_rng(3000 + seed)
    while True:
        table = TableState.random(ROWS, COLS, rng)
        if pieces(table.cells):
            return table


def holding_intervals(actions: list[dict], arm: str) -> list[tuple[str, float, float]]:
    """(cell, from, to) while ``arm`` holds a cell: from the start of the move to it until the
    end of the activity that takes the arm away (a move, or an assemble to the pack bin)."""
    out, here, since = [], None, 0.0
    for a in [a for a in actions if a["arm"] == arm]:
        leaves = a["action"] == "move" or a["action"] == "assemble"
        if here is not None and leaves:
            out.append((here, since, a["t1"]))
            here = None
        if a["action"] == "move" and a["cell"] != "home":
            here, since = a["cell"], a["t0"]
    if here is not None:
        out.append((here, since, np.inf))
    return out


_SCENE: list[CellScene] = []
"""The scene the episodes run in (the worker processes inherit it)."""


def _episode(i: int) -> dict:
    """Episode ``i`` run and checked: what the tests assert on."""
    scene = _SCENE[0]
    team = scene.team
    table, rule, people = _table(i), "greedy" if i % 4 < 2 else "fixed", i % 2 == 1
    r = simulate_team(scene, table, RULES[rule], humans_per_min=RATE if people else 0.0, seed=i, time_limit_s=240.0)
    paths = r.trajectories()
    d = arm_distances(scene, paths[0].q, paths[1].q, scene.scenes[0].tick_k)
    for path, model in zip(paths, team.models, strict=True):
        assert_within_limits(path, model.limits, *model.position_limits)
    both = [(c0, max(s0, s1), min(t0, t1))
            for (c0, s0, t0), (c1, s1, t1) in itertools.product(*(holding_intervals(r.actions, n) for n in team.names))
            if c0 == c1 and t0 > s1 and t1 > s0]
    audits = []
    if r.intrusions:
        for k, path in enumerate(paths):
            sim = SimpleNamespace(scene=scene.scenes[k], spec=scene.scenes[k].spec, model=team.models[k])
            audits.append(audit(sim, SimpleNamespace(intrusions=r.intrusions, period=team.period), path))
    plan = None if people else run(team, table, RULES[rule], rule)
    return {
        "what": f"episode {i} [{table}] {rule}{' with people' if people else ''}", "people": people,
        "samples": (len(paths[0].t), len(paths[1].t), round(r.end_s / team.period) + 1),
        "min_distance": float(d.min()), "at": float(paths[0].t[int(d.argmin())]),
        "tick_distance": float(d[:: scene.scenes[0].tick_k].min()), "sim_distance": r.arm_separation.distance,
        "ticks_measured": r.arm_separation.ticks, "held_by_both": both, "sim_held_by_both": r.held_by_two,
        "done": r.done, "reason": r.reason, "table_done": r.table.done, "total_s": r.total_s, "end_s": r.end_s,
        "packed": sum(r.packed), "accounted": pieces(table.cells) + pieces_added_by_people(r) - pieces(r.table.cells),
        "audits": audits, "preemptions": r.preemptions, "human_events": r.human_events,
        "actions": sorted((a["arm"], a["action"], a["cell"], a["t0"], a["t1"]) for a in r.actions),
        "planned": None if plan is None else sorted((a.arm, a.action, a.cell, a.t0, a.t1) for a in plan.steps
                                                  if a.action != "wait"),
        "plan_end": None if plan is None else (plan.done, plan.total_s),
        "concurrent": _concurrent(r.actions, team.names),
    }


def _concurrent(actions: list[dict], names: tuple[str, str]) -> float:
    """Seconds during which both arms were in an action."""
    spans = [[(a["t0"], a["t1"]) for a in actions if a["arm"] == n] for n in names]
    return sum(max(0.0, min(t0, t1) - max(s0, s1)) for (s0, t0), (s1, t1) in itertools.product(*spans))


@pytest.fixture(scope="module")
def episodes(scene):
    """Every episode's facts, computed in two processes (the machine's cores)."""
    _SCENE[:] = [scene]
    with multiprocessing.get_context("fork").Pool(2) as pool:
        return pool.map(_episode, range(EPISODES), chunksize=1)


def test_the_arms_never_touch_at_any_sample(episodes):
    for e in episodes:
        assert e["samples"][0] == e["samples"][1] == e["samples"][2], e["what"]
        assert e["min_distance"] > 0.0, f"{e['what']}: the arms touch at {e['at']} s"
        # The simulator's python-fcl distance at the control ticks is never below this one's
        # (capsules around cylinders can only be closer) at the same instants, but for FCL's
        # GJK tolerance.
        assert e["tick_distance"] <= e["sim_distance"] + 1e-4, e["what"]
        assert e["ticks_measured"] >= e["samples"][0] // 10 - 1, e["what"]
    # The arms did work side by side, and close to each other.
    assert sum(e["concurrent"] > 0 for e in episodes) >= EPISODES // 2
    assert min(e["tick_distance"] for e in episodes) < 0.15
    assert sum(e["human_events"] > 0 for e in episodes) >= 0.6 * EPISODES // 2  # people did come in


def test_no_cell_is_ever_held_by_both_arms(episodes):
    for e in episodes:
        assert e["held_by_both"] == [] and e["sim_held_by_both"] == 0, e["what"]


def test_every_piece_is_accounted_for(episodes):
    for e in episodes:
        # Or the rule locks the arms or goes round in circles (the fixed order can), as in the game.
        ended = e["done"] or e["reason"].startswith(("time limit", "stopped after")) or "can do nothing" in e["reason"]
        assert ended, f"{e['what']}: {e['reason']}"
        if e["done"]:
            assert e["table_done"] and e["total_s"] <= e["end_s"]
        assert e["packed"] == e["accounted"], e["what"]
    assert sum(e["done"] for e in episodes) >= EPISODES - 3


def test_without_people_the_simulation_takes_the_planned_time(episodes):
    for e in (e for e in episodes if not e["people"]):
        assert e["actions"] == e["planned"], e["what"]
        assert e["done"] == e["plan_end"][0], e["what"]
        if e["done"]:
            assert e["total_s"] == e["plan_end"][1], e["what"]


def test_each_arm_keeps_its_protective_distance_from_people(episodes):
    for e in episodes:
        for k, checks in enumerate(e["audits"]):
            assert checks["margin"] >= 0.0, f"{e['what']}: arm {k} moved {-checks['margin']:.4f} m inside S_p"
            assert checks["distance"] > 0.0, f"{e['what']}: arm {k} touched a person"
    assert sum(e["preemptions"] for e in episodes) >= 5  # people did stop the arms


def test_same_seed_same_episode(scene):
    table = _table(7)
    a, b = (simulate_team(scene, table, greedy, humans_per_min=RATE, seed=5) for _ in range(2))
    assert a.timeline.to_dict() == b.timeline.to_dict() and a.export_dict() == b.export_dict()


def test_arms_closer_than_the_protective_stop_distance_stop_both(scene, monkeypatch):
    # A stop distance the arms come within when one works next to the other's home (0.67 m
    # apart at home): the collision agent takes both arms, the moving one brakes on its path
    # and the episode ends, saying so.
    monkeypatch.setattr(team_module, "ARM_STOP", 0.3)
    result = simulate_team(scene, TableState.parse("P,P;P,P;P,P", ROWS, COLS), greedy, humans_per_min=0.0)
    assert not result.done and result.reason.startswith("protective stop: two arms came 29"), result.reason
    assert result.arm_separation.distance < 0.3 and result.preemptions == 1 and result.end_s > 0.0
    for path in result.trajectories():
        assert np.allclose(path.qd[-1], 0.0, atol=1e-12) and np.allclose(path.qdd[-1], 0.0, atol=1e-9)  # both still
    brakes = [p for pieces in result.pieces for p in pieces if p.action == "brake"]
    assert brakes and max(p.n for p in brakes) * scene.team.period <= scene.scenes[0].spec.safety.stopping_time
