"""The collision agent decides from what its sensors say: stop when too close, release when
nobody is in the cell."""

from __future__ import annotations

from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import MANIPULATOR, fixed_authority
from lvibra.society.collision import CollisionAgent, Proximity
from lvibra.society.society import SpecialAgent


def setup(readings, present):
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True})
    agent = CollisionAgent(lambda: readings.pop(0), lambda: present[0])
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
    assert agent.watch() == near and agent.stops == 1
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
