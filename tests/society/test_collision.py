"""The collision agent decides from what its sensors say: slow the arm where a lower speed
keeps S_p within the separation, stop it when none does, release it when nobody is in the cell
or (under SSM) when its clearance has held for the restart delay."""

from __future__ import annotations

from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import MANIPULATOR, fixed_authority
from lvibra.society.collision import Clearance, CollisionAgent, Order, Proximity, Restart
from lvibra.society.society import SpecialAgent


def setup(readings, present, clearances=None, restart=None):
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True})
    clearance = None if clearances is None else (lambda: clearances.pop(0))
    agent = CollisionAgent(lambda: readings.pop(0), lambda: present[0], clearance, restart)
    worker = AutonomousAgent("assembly")
    special.add(agent)
    special.add(worker)
    worker.request(MANIPULATOR)
    special.society.deliver()
    return special, agent, worker


def test_it_stops_the_arm_only_when_the_distance_reaches_the_threshold():
    far, near = Proximity(1.0, 0.5, 0.9, True), Proximity(0.9, 0.5, 0.9, True)
    special, agent, worker = setup([None, far, near], [True])
    assert agent.watch() is None and agent.watch() is None  # nobody; then far enough
    order = agent.watch()
    assert order.stop and order.proximity == near and agent.stops == 1
    special.society.deliver()
    assert agent.held == {MANIPULATOR} and worker.held == set()  # rule 2: the worker is preempted
    assert agent.world.facts["separation_m"] == 0.9


def test_it_keeps_the_arm_while_someone_is_in_the_cell_then_hands_it_back():
    present = [True]
    special, agent, worker = setup([Proximity(0.1, 0.5, 0.6, False)], present)
    agent.watch()
    special.society.deliver()
    assert agent.hold() and agent.hold()
    present[0] = False
    assert not agent.hold()
    special.society.deliver()
    assert worker.held == {MANIPULATOR} and agent.held == set()  # the interrupted agent again


RESTART = Restart(margin=0.35, delay=0.02)


def test_under_ssm_it_slows_the_arm_and_stops_it_only_when_no_speed_will_do():
    slower = Proximity(0.9, 0.5, 0.95, True, speed=1.0, override=0.45)
    faster = Proximity(2.0, 0.5, 0.6, True, speed=0.45, override=0.6)
    as_is = Proximity(2.0, 0.5, 0.6, True, speed=0.45, override=None)
    none = Proximity(0.6, 0.5, 0.7, True, speed=0.45, override=0.0)
    special, agent, worker = setup([slower, faster, as_is, none], [True], [], RESTART)
    assert agent.watch() == Order(slower, 0.45) and agent.watch() == Order(faster, 0.6)
    assert agent.watch() is None and worker.held == {MANIPULATOR} and agent.stops == 0  # slowing takes nothing
    assert agent.watch() == Order(none, 0.0) and agent.stops == 1
    special.society.deliver()
    assert agent.held == {MANIPULATOR} and worker.held == set()


def test_a_stopped_arm_restarts_once_the_clearance_holds_for_the_delay():
    stop = Proximity(0.6, 0.5, 0.7, True, override=0.0)
    # Needed: 1.0 + margin 0.35. Clear twice, then not, then three times in a row (0.02 s).
    readings = [1.36, 1.36, 1.34, 1.36, 1.36, 1.36]
    clearances = [Clearance(d, 1.0, 0.01 * k) for k, d in enumerate(readings)]
    special, agent, worker = setup([stop], [True], clearances, RESTART)
    agent.watch()
    special.society.deliver()
    assert [agent.hold() for _ in range(5)] == [True] * 5
    assert not agent.hold() and agent.restarts == 1  # at 0.05 s: clear since 0.03 s
    special.society.deliver()
    assert worker.held == {MANIPULATOR} and agent.held == set()


def test_a_restart_needs_a_reading_after_the_stop_and_more_than_the_need():
    # No delay: still not at the first reading after the stop; exactly what is needed is not
    # enough (the first tick of the resumed motion would stop it again).
    stop = Proximity(0.6, 0.5, 0.7, True, override=0.0)
    clearances = [Clearance(2.0, 1.0, 0.0), Clearance(1.0, 1.0, 0.01), Clearance(1.01, 1.0, 0.02)]
    special, agent, _worker = setup([stop], [True], clearances, Restart(margin=0.0, delay=0.0))
    agent.watch()
    special.society.deliver()
    assert agent.hold() and agent.hold()
    assert not agent.hold() and agent.restarts == 1
