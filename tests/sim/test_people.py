"""A visit goes through its phases in order; the deed changes the table as Deed says."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import Deed, TableState
from lvibra.kinematics.ik import solve_ik
from lvibra.kinematics.robot import tool_down_rotation
from lvibra.sim.clock import Clock
from lvibra.sim.people import WALK_CLEARANCE, People, Phase
from lvibra.sim.scene import Scene
from lvibra.sim.simulator import CellSimulator
from lvibra.sim.timeline import EventKind, Timeline
from lvibra.society.cell import CellState


class Box:
    now = 0.0


class ArmAt:
    """An arm standing still at a configuration (all the people look at)."""

    def __init__(self, q):
        self.q = q


@pytest.fixture(scope="module")
def sim(panda_model):
    return CellSimulator(load_cell("panda"), panda_model)


def test_the_phases_follow_the_visit_in_order(sim):
    visit = sim.visit(0.5, 0, "P")
    ends = [phase.ends(visit) for phase in Phase]
    assert ends == sorted(ends) and ends[-1] == visit.t1 and next(iter(Phase)) is Phase.WALKING_IN


@pytest.mark.parametrize("deed", list(Deed))
def test_a_visit_enters_reaches_acts_looks_and_leaves(sim, deed):
    scene: Scene = sim.scene
    model = sim.model
    cell = CellState(model.layout, model.move_s, 0, TableState.parse("T,*;*,*"))
    clock, timeline, looks = Clock(model.period, scene.tick_k, Box()), Timeline(), []
    visit = sim.visit(0.0, 0, deed)
    people = People(scene, [visit], cell, [(scene, ArmAt(model.location_q[0]))], clock, timeline,
                    lambda: looks.append(clock.k))
    phases = []
    for k in range(0, round(visit.t1 / model.period) + 2 * scene.tick_k, scene.tick_k):
        clock.set(k)
        people.advance(k)
        phases.append(people.phase if people.present() else None)
    assert [e.kind for e in timeline.events] == [EventKind.HUMAN_ENTER, EventKind.HUMAN_REACH,
                                                  EventKind.HUMAN_DEED, EventKind.HUMAN_LEAVE]
    assert cell.table.cells[0] == deed.after(TableState.parse("T,*;*,*").cells[0])
    # The camera looks at once: at the first tick at or after the deed.
    assert looks == [math.ceil(visit.t_deed / model.period / scene.tick_k - 1e-9) * scene.tick_k]
    seen = [p for i, p in enumerate(phases) if p is not None and (i == 0 or phases[i - 1] != p)]
    assert seen == list(Phase) and phases[-1] is None and people.next == 1
    assert len(people.tracks(clock.k)[0].t) == round(visit.t1 / scene.tick_k / model.period) + 1


def test_still_counts_the_ticks_before_the_next_milestone(sim):
    """People.still(k, tick) is the number of ticks from k at which advance would do nothing:
    advanced tick by tick, the first event comes exactly after that many."""
    scene: Scene = sim.scene
    model = sim.model
    visits = [sim.visit(0.5, 0, "P"), sim.visit(9.0, 1, "T")]

    def people():
        cell = CellState(model.layout, model.move_s, 0, TableState.parse("*,*;*,*"))
        clock, timeline = Clock(model.period, scene.tick_k, Box()), Timeline()
        return People(scene, list(visits), cell, [(scene, ArmAt(model.location_q[0]))], clock, timeline,
                      lambda: None), clock, timeline

    probe, clock, timeline = people()
    end = round(visits[-1].t1 / model.period) + scene.tick_k
    counted = 0
    for k in range(0, end, scene.tick_k):
        clock.set(k)
        quiet = probe.still(k, scene.tick_k)
        before = (probe.active, probe.phase, probe.next, len(timeline.events))
        probe.advance(k)
        # The people move on to a new phase exactly where no tick is quiet.
        assert ((probe.active, probe.phase, probe.next, len(timeline.events)) == before) == (quiet > 0), k
        counted += quiet == 0
    assert counted == 10  # two visits: they come in, reach, act, are out of the cell, leave
    assert probe.still(end, scene.tick_k) > 10**9  # nobody left to come


def test_a_person_walking_into_an_arm_standing_at_the_edge_stops_short(sim):
    """The arm stands with its tool over the people's edge; the person walking up to c0 stops
    at the last tick clear of it, keeps the hand back, and leaves; the ticks still() counts are
    exactly those at which advance changes nothing, and jumping over them stops the person
    at the same place."""
    scene: Scene = sim.scene
    model = sim.model
    edge = pin.SE3(tool_down_rotation(0.0), np.array([0.75, 0.0, 0.25]))  # panda: people at +x, edge x = 0.85
    arm = ArmAt(solve_ik(scene.robot, edge, seeds=[model.location_q[0]]).q)
    visit = sim.visit(0.5, 0, "P")

    def run(jump: bool):
        cell = CellState(model.layout, model.move_s, 0, TableState.parse("*,*;*,*"))
        clock, timeline = Clock(model.period, scene.tick_k, Box()), Timeline()
        people = People(scene, [visit], cell, [(scene, arm)], clock, timeline, lambda: None)
        k, end = 0, round(visit.t1 / model.period) + scene.tick_k
        while k < end:
            clock.set(k)
            quiet = people.still(k, scene.tick_k)
            before = (people.active, people.phase, people.next, len(timeline.events))
            people.advance(k)
            assert ((people.active, people.phase, people.next, len(timeline.events)) == before) == (quiet > 0), k
            k += scene.tick_k * (max(quiet, 1) if jump else 1)
        return people, cell, timeline

    people, cell, timeline = run(jump=False)
    [stop] = [e for e in timeline.events if e.kind is EventKind.HUMAN_STOP]
    seen = people.visits[0]
    assert seen.stop_out == pytest.approx(stop.detail["out_m"], abs=1e-6) and 0.05 < seen.stop_out < visit.approach
    assert not seen.reaches and str(cell.table) == "*,*;*,*"  # no deed
    assert [e.kind for e in timeline.events] == [EventKind.HUMAN_ENTER, EventKind.HUMAN_STOP, EventKind.HUMAN_REACH,
                                                  EventKind.HUMAN_LEAVE]
    human = scene.humans[0]
    for t in np.arange(seen.t0, seen.t1, 0.01):  # never closer than the clearance (checked at the ticks)
        assert scene.world.distance_to_group(arm.q, human.body(human.posture(seen, float(t)))) >= WALK_CLEARANCE - 0.02
    jumped, _, jumped_timeline = run(jump=True)
    assert jumped.visits == people.visits and jumped_timeline.to_dict() == timeline.to_dict()
