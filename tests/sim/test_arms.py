"""Three arms in the simulated cell (panda3 on 2x2) through the code that runs two: seeded
episodes with people, each audited as ``lvibra audit`` audits it (every arm against S_p at every
1 ms sample, its limits, its stops, every pair of arms by the audit's own capsule distances),
every pair also measured here with coal on the URDF collision geometry; without people the
simulation takes exactly the time the game's play says. In episode 8 the collision agent stops
west on its carry near the people's edge, and the person walking in stops short of it (before,
they walked into the stopped arm)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lvibra.audit.episode import audit_episode, run_episode
from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import TableState
from lvibra.learning.solvers.team_plan import fixed, greedy
from lvibra.motion.conflicts import CLEARANCE
from lvibra.sim.cell_scene import CellScene
from lvibra.sim.game import simulate_team
from lvibra.sim.people import WALK_CLEARANCE
from lvibra.sim.timeline import EventKind
from lvibra.task.play import run
from tests.conftest import ArmDistance, team_for

pytestmark = pytest.mark.slow  # audited episodes with people

RATE = 12.0
"""People per minute: a person in the cell for much of each episode."""


@pytest.fixture(scope="module")
def scene() -> CellScene:
    return CellScene.of_team(load_shared_cell("panda3", 2, 2), team_for(2, 2, "panda3"))


@pytest.mark.parametrize("episode", [1, 8])  # dynamic (greedy) and fixed authority
def test_episodes_with_people_pass_the_audit_and_keep_every_pair_of_arms_apart(scene, episode):
    result = run_episode(scene, episode, RATE)
    audit = audit_episode(scene, episode, RATE, result=result)
    assert audit.violations == (), audit.violations
    stops = [e for e in result.timeline.events if e.kind is EventKind.HUMAN_STOP]
    if episode == 8:
        [stop] = stops
        visit = result.intrusions[stop.detail["id"]]
        assert visit.stop_out == pytest.approx(stop.detail["out_m"], abs=1e-6) and visit.stop_out > 0.0
        assert not visit.reaches and audit.distance >= WALK_CLEARANCE - 1e-3
    assert result.done and sum(result.packed) > 0 and len(result.packed) == 3
    assert result.human_events > 0 and audit.arm_distance is not None and audit.arm_distance > 0.0
    paths = result.trajectories()
    assert len({len(p.t) for p in paths}) == 1
    for i, j in itertools.combinations(range(3), 2):
        distance = ArmDistance(scene.team, "panda3", (i, j))
        closest = min(distance(paths[i].q[s], paths[j].q[s]) for s in range(0, len(paths[i].t), 20))
        assert closest >= CLEARANCE - 1e-6, (episode, scene.team.names[i], scene.team.names[j], closest)


@pytest.mark.parametrize(("table", "rule"), [("P,PT;T,P", greedy), ("PT,P;P,PT", fixed)])
def test_without_people_the_simulation_takes_the_games_time(scene, table, rule):
    start = TableState.parse(table)
    result = simulate_team(scene, start, rule, humans_per_min=0.0, seed=0)
    plan = run(scene.team, start, rule, "rule")
    assert result.done and plan.done
    assert result.total_s == pytest.approx(plan.total_s, abs=1e-9)
    assert result.held_by_two == 0
    assert sorted((a["arm"], a["action"], a["cell"]) for a in result.actions) == \
        sorted((a.arm, a.action, "home" if a.cell == "home" else a.cell) for a in plan.steps if a.action != "wait")
    assert np.isfinite(result.arm_separation.distance)
