"""The protocol and language of interaction: every exchange between agents is a Message, posted
to a :class:`Postbox` (the society, or anything else that delivers messages in order)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol


class Kind(str, Enum):
    """What a message asks for or tells."""

    REQUEST = "request"
    """Ask for control of a resource."""
    GRANT = "grant"
    """Control of a resource is given."""
    DENY = "deny"
    """Control is refused (a higher- or equal-authority agent holds it, rule 3)."""
    RELEASE = "release"
    """The holder gives a resource back."""
    PREEMPT = "preempt"
    """The resource is taken from the receiver by a higher-authority agent (rule 2)."""
    INFORM = "inform"
    """A fact for the receiver's world model (a table change, a human's presence)."""
    GOAL = "goal"
    """A task for the receiver (e.g. the control agent tells the cleaning agent: clean c3)."""


@dataclass(frozen=True)
class Message:
    """One message. ``receiver`` "*" broadcasts to every enabled agent."""

    kind: Kind
    sender: str
    receiver: str
    resource: str = ""
    content: dict[str, Any] = field(default_factory=dict)
    time: float = 0.0
    """Simulation time it was sent [s]."""


class Postbox(Protocol):
    """Where an agent's communicator posts: it delivers messages in the order they are posted
    and keeps the time they are stamped with."""

    now: float
    """Simulation time [s]."""

    def post(self, message: Message) -> None:
        """Queue ``message`` for delivery."""
