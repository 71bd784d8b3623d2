"""AutonomousAgent: the paper's agent model (section 3, Fig. 2), one class for every agent.

Its eight components:

1. ``communicator`` -- sends and receives messages, and nothing else reaches the agent;
2. ``planner_executor`` -- builds and runs the plan of the agent's task (``plan`` and ``act``);
3. ``primitives`` -- the primitive agents: named sensing and acting functions;
4. ``protocol`` -- the message kinds the agent speaks;
5. ``authority`` -- the society's authority structure (resource x agent -> priority);
6. ``rules`` -- the conducting rules, enforced by the society's resource protocol;
7. ``members`` -- the set of agents in the society, as this agent knows it;
8. ``world`` -- the symbolic world model (table, arm, humans).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from lvibra.society.authority import AuthorityStructure
from lvibra.society.messages import Kind, Message, Postbox

RULES = (
    "1: only one agent can control a resource at a given moment",
    "2: at any moment an agent can take control of a resource from an agent of lower authority",
    "3: an agent can take a resource from a higher-authority agent only when that agent releases it",
)
"""The conducting rules of VIBRA (section 3), as the agents know them."""


@dataclass
class WorldModel:
    """What an agent believes about the cell: symbols, not geometry."""

    facts: dict[str, Any] = field(default_factory=dict)

    def update(self, facts: dict[str, Any]) -> None:
        """Merge new facts (an INFORM's content)."""
        self.facts.update(facts)


class Communicator:
    """An agent's only door to the society: an inbox, and a send to its postbox."""

    def __init__(self, owner: AutonomousAgent) -> None:
        self.owner = owner
        self.inbox: deque[Message] = deque()
        self.postbox: Postbox | None = None
        """Where sent messages go: the society the agent is in, None outside one."""

    def send(self, kind: Kind, receiver: str, resource: str = "", **content: Any) -> None:
        """Post a message to the society (it is delivered in order)."""
        postbox = self.postbox
        if postbox is None:
            raise RuntimeError(f"agent {self.owner.name} is not in a society")
        postbox.post(Message(kind, self.owner.name, receiver, resource, content, postbox.now))

    def receive(self, message: Message) -> None:
        """Called by the society; the planner-executor reacts to it."""
        if message.kind not in self.owner.protocol:
            return
        self.inbox.append(message)
        if message.kind is Kind.INFORM:
            self.owner.world.update(message.content)
        self.owner.on_message(message)


class AutonomousAgent:
    """Base of every agent. Subclasses give the planner-executor: ``on_message`` and ``act``."""

    def __init__(self, name: str, primitives: dict[str, Callable[..., Any]] | None = None) -> None:
        self.name = name
        self.communicator = Communicator(self)
        self.primitives: dict[str, Callable[..., Any]] = dict(primitives or {})
        self.protocol: frozenset[Kind] = frozenset(Kind)
        self.authority: AuthorityStructure | None = None
        self.rules = RULES
        self.members: set[str] = set()
        self.world = WorldModel()
        self.held: set[str] = set()
        """Resources this agent controls, as the protocol's grants and preempts told it."""

    def join(self, postbox: Postbox, authority: AuthorityStructure) -> None:
        """Enter a society: messages go to ``postbox``, priorities come from ``authority``."""
        self.communicator.postbox = postbox
        self.authority = authority

    def leave(self) -> None:
        """Leave the society: nothing more can be sent."""
        self.communicator.postbox = None

    def on_message(self, message: Message) -> None:
        """The planner-executor's reaction to a delivered message (default: track grants)."""
        if message.kind is Kind.GRANT:
            self.held.add(message.resource)
        elif message.kind is Kind.PREEMPT:
            self.held.discard(message.resource)
        elif message.kind is Kind.INFORM and "members" in message.content:
            self.members = set(message.content["members"])

    def request(self, resource: str) -> None:
        """Ask the protocol for ``resource``."""
        self.communicator.send(Kind.REQUEST, "protocol", resource)

    def release(self, resource: str) -> None:
        """Give ``resource`` back."""
        self.held.discard(resource)
        self.communicator.send(Kind.RELEASE, "protocol", resource)
