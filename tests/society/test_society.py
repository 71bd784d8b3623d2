"""The society: message delivery, the special agent's changes, every agent's eight parts."""

from __future__ import annotations

import pytest

from lvibra.society.agent import RULES, AutonomousAgent
from lvibra.society.authority import CAMERA, MANIPULATOR, fixed_authority
from lvibra.society.messages import Kind
from lvibra.society.society import SpecialAgent


def make():
    special = SpecialAgent(fixed_authority(), {MANIPULATOR: True, CAMERA: False})
    agents = {name: AutonomousAgent(name) for name in ("collision", "cleaning", "assembly")}
    for agent in agents.values():
        special.add(agent)
    special.society.deliver()
    return special, agents


def test_every_agent_has_the_eight_parts():
    _, agents = make()
    a = agents["cleaning"]
    assert a.communicator and callable(a.on_message) and isinstance(a.primitives, dict)
    assert Kind.REQUEST in a.protocol and a.authority is not None and a.rules == RULES
    assert a.members == {"collision", "cleaning", "assembly"} and a.world is not None


def test_requests_go_through_the_protocol_and_preempt_by_authority():
    special, agents = make()
    society = special.society
    agents["assembly"].request(MANIPULATOR)
    society.deliver()
    assert agents["assembly"].held == {MANIPULATOR}
    agents["collision"].request(MANIPULATOR)
    society.deliver()
    assert agents["collision"].held == {MANIPULATOR} and agents["assembly"].held == set()
    kinds = [(m.kind, m.receiver) for m in society.log[-3:]]
    assert (Kind.PREEMPT, "assembly") in kinds and (Kind.GRANT, "collision") in kinds
    agents["collision"].release(MANIPULATOR)
    society.deliver()
    assert agents["assembly"].held == {MANIPULATOR}  # the preempted agent gets it back


def test_disabled_agent_gets_no_grant_and_no_message_and_a_new_one_joins():
    special, agents = make()
    society = special.society
    agents["cleaning"].request(MANIPULATOR)
    agents["assembly"].request(MANIPULATOR)
    society.deliver()
    special.disable("assembly")
    agents["cleaning"].release(MANIPULATOR)
    agents["cleaning"].communicator.send(Kind.INFORM, "*", table="P,T;*,*")
    society.deliver()
    assert agents["assembly"].held == set() and "table" not in agents["assembly"].world.facts
    assert agents["collision"].world.facts["table"] == "P,T;*,*"
    late = AutonomousAgent("camera")
    special.add(late)
    late.request(CAMERA)
    agents["cleaning"].request(CAMERA)
    society.deliver()
    assert late.held == {CAMERA} and agents["cleaning"].held == {CAMERA}  # shared
    assert "camera" in agents["collision"].members and "assembly" not in agents["collision"].members
    special.destroy()
    assert not special.society.agents


def test_an_agent_posts_to_any_postbox_stamped_with_its_time():
    class Postbox:
        def __init__(self):
            self.now, self.messages = 2.5, []

        def post(self, message):
            self.messages.append(message)

    agent, box = AutonomousAgent("camera"), Postbox()
    agent.join(box, fixed_authority())
    agent.request(CAMERA)
    assert [(m.kind, m.sender, m.resource, m.time) for m in box.messages] == [(Kind.REQUEST, "camera", CAMERA, 2.5)]
    agent.leave()
    with pytest.raises(RuntimeError, match="not in a society"):
        agent.request(CAMERA)
