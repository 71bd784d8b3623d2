"""Society: the agents, the message bus and the resource protocol, run by a special agent.

Messages are delivered in the order they are posted. REQUEST and RELEASE go to the resource
protocol (which enforces the conducting rules and answers with GRANT, DENY, PREEMPT); every
other message goes to its receiver, or to every enabled agent for receiver "*". A disabled or
removed agent receives nothing and is granted nothing; an agent added while the society runs
takes part from the next message on. Every delivered message is kept in ``log``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from lvibra.errors import LvibraError
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import AuthorityStructure
from lvibra.society.messages import Kind, Message
from lvibra.society.resources import PROTOCOL, ResourceManager


class Society:
    """The agents of a cell and what they share."""

    def __init__(self, authority: AuthorityStructure, resources: dict[str, bool]) -> None:
        self.authority = authority
        self.protocol = ResourceManager(authority, resources)
        self.agents: dict[str, AutonomousAgent] = {}
        self.enabled: set[str] = set()
        self.queue: deque[Message] = deque()
        self.log: list[Message] = []
        self.now = 0.0
        """Simulation time [s], set by whoever runs the society."""
        self.on_deliver: Callable[[Message], None] | None = None
        """Called with every message as it is delivered (the simulation's timeline)."""

    def post(self, message: Message) -> None:
        """Queue a message for delivery."""
        self.queue.append(message)

    def deliver(self) -> int:
        """Deliver every queued message (and those they cause); returns how many."""
        count = 0
        while self.queue:
            message = self.queue.popleft()
            count += 1
            self.log.append(message)
            if self.on_deliver is not None:
                self.on_deliver(message)
            if message.receiver == PROTOCOL:
                if message.kind is Kind.REQUEST:
                    self.queue.extend(self.protocol.request(message.sender, message.resource, self.now))
                elif message.kind is Kind.RELEASE:
                    self.queue.extend(
                        m for m in self.protocol.release(message.sender, message.resource, self.now)
                        if m.kind is not Kind.RELEASE
                    )
                continue
            receivers = sorted(self.enabled) if message.receiver == "*" else [message.receiver]
            for name in receivers:
                if name in self.enabled and name != message.sender:
                    self.agents[name].communicator.receive(message)
        return count


class SpecialAgent(AutonomousAgent):
    """Creates and destroys the society; adds, removes, disables and enables agents."""

    def __init__(self, authority: AuthorityStructure, resources: dict[str, bool]) -> None:
        super().__init__("special")
        self.society = Society(authority, resources)
        """The society this agent runs."""
        self.join(self.society, authority)

    def _announce(self) -> None:
        self.communicator.send(Kind.INFORM, "*", members=sorted(self.society.enabled))

    def add(self, agent: AutonomousAgent) -> None:
        """Bring ``agent`` into the running society, enabled."""
        society = self.society
        if agent.name in society.agents or agent.name in (PROTOCOL, "*", self.name):
            raise LvibraError(f"an agent named {agent.name!r} is already in the society")
        agent.join(society, society.authority)
        society.agents[agent.name] = agent
        self.enable(agent.name)

    def enable(self, name: str) -> None:
        """Let a disabled agent take part again."""
        society = self._society_with(name)
        society.enabled.add(name)
        society.protocol.enable(name)
        self._announce()

    def disable(self, name: str) -> None:
        """Stop an agent: it loses its resources and gets no message nor grant until enabled."""
        society = self._society_with(name)
        society.enabled.discard(name)
        society.agents[name].held.clear()
        society.queue.extend(m for m in society.protocol.disable(name, society.now) if m.kind is Kind.GRANT)
        self._announce()

    def remove(self, name: str) -> None:
        """Take an agent out of the society for good."""
        self.disable(name)
        society = self._society_with(name)
        society.agents.pop(name).leave()

    def destroy(self) -> None:
        """End the society: every agent is removed."""
        society = self.society
        for name in list(society.agents):
            self.remove(name)
        society.deliver()

    def _society_with(self, name: str) -> Society:
        society = self.society
        if name not in society.agents:
            raise LvibraError(f"no agent {name!r} in the society; agents: {', '.join(society.agents)}")
        return society
