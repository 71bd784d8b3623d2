"""Resources and the protocol that shares them: the three conducting rules, enforced here.

Every request and release goes through :class:`ResourceManager`, so no caller can break a rule:

1. only one agent controls an exclusive resource at a time;
2. an agent may take a resource at any moment from a lower-authority holder, who is preempted;
3. from a holder of higher or equal authority it gets the resource only when that holder
   releases it: the request is denied and waits, and on the release the highest-authority
   waiting agent is granted it.

A shared resource (the camera) never conflicts: every enabled agent that asks gets it.
Disabled or removed agents are never granted anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lvibra.errors import LvibraError
from lvibra.society.authority import AuthorityStructure
from lvibra.society.messages import Kind, Message

PROTOCOL = "protocol"
"""The sender name of the protocol's own messages."""


@dataclass
class Resource:
    """A part of the system time-shared by agents."""

    name: str
    exclusive: bool
    holders: list[str] = field(default_factory=list)
    waiting: list[str] = field(default_factory=list)
    """Agents whose request was denied under rule 3, in request order."""


class ResourceManager:
    """Grants, denies, preempts and releases resources under the three rules."""

    def __init__(self, authority: AuthorityStructure, resources: dict[str, bool]) -> None:
        self.authority = authority
        self.resources = {name: Resource(name, exclusive) for name, exclusive in resources.items()}
        self.enabled: set[str] = set()

    def _resource(self, name: str) -> Resource:
        if name not in self.resources:
            raise LvibraError(f"no resource {name!r}; resources: {', '.join(self.resources)}")
        return self.resources[name]

    def holder(self, resource: str) -> str | None:
        """The agent controlling an exclusive resource, or None."""
        r = self._resource(resource)
        return r.holders[0] if r.holders else None

    def holds(self, agent: str, resource: str) -> bool:
        """True when ``agent`` controls ``resource``."""
        return agent in self._resource(resource).holders

    def request(self, agent: str, resource: str, time: float = 0.0) -> list[Message]:
        """Handle a request; returns the messages it causes (grant / deny / preempt)."""
        r = self._resource(resource)
        if agent not in self.enabled:
            return [Message(Kind.DENY, PROTOCOL, agent, resource, {"reason": "not an enabled agent"}, time)]
        if agent in r.holders:
            return [Message(Kind.GRANT, PROTOCOL, agent, resource, {"already": True}, time)]
        if not r.exclusive or not r.holders:
            r.holders.append(agent)
            self._unwait(r, agent)
            return [Message(Kind.GRANT, PROTOCOL, agent, resource, {}, time)]
        holder = r.holders[0]
        if self.authority.outranks(resource, agent, holder):  # rule 2
            r.holders[0] = agent
            self._unwait(r, agent)
            if holder not in r.waiting:
                r.waiting.append(holder)  # it gets the resource back when the preemptor releases
            return [
                Message(Kind.PREEMPT, agent, holder, resource, {"by": agent}, time),
                Message(Kind.GRANT, PROTOCOL, agent, resource, {"preempted": holder}, time),
            ]
        if agent not in r.waiting:  # rule 3: wait for the release
            r.waiting.append(agent)
        return [Message(Kind.DENY, PROTOCOL, agent, resource, {"holder": holder}, time)]

    def release(self, agent: str, resource: str, time: float = 0.0) -> list[Message]:
        """``agent`` gives ``resource`` back (or withdraws its waiting request)."""
        r = self._resource(resource)
        self._unwait(r, agent)
        if agent not in r.holders:
            return []
        r.holders.remove(agent)
        out = [Message(Kind.RELEASE, agent, PROTOCOL, resource, {}, time)]
        if r.exclusive and not r.holders:
            out += self._grant_next(r, time)
        return out

    def next_holder(self, resource: str) -> str | None:
        """Who gets ``resource`` when its holder releases it: the waiting agent of highest
        authority (among equals, the one that asked first), or None."""
        r = self._resource(resource)
        candidates = [a for a in r.waiting if a in self.enabled]
        if not candidates:
            return None
        return max(candidates, key=lambda a: (self.authority.priority(r.name, a), -r.waiting.index(a)))

    def _grant_next(self, r: Resource, time: float) -> list[Message]:
        best = self.next_holder(r.name)
        if best is None:
            return []
        r.waiting.remove(best)
        r.holders.append(best)
        return [Message(Kind.GRANT, PROTOCOL, best, r.name, {"after_release": True}, time)]

    @staticmethod
    def _unwait(r: Resource, agent: str) -> None:
        if agent in r.waiting:
            r.waiting.remove(agent)

    def enable(self, agent: str) -> None:
        """Let ``agent`` take part in resource sharing."""
        self.enabled.add(agent)

    def disable(self, agent: str, time: float = 0.0) -> list[Message]:
        """Stop ``agent``: it loses what it holds and waits for, and is granted nothing more."""
        self.enabled.discard(agent)
        out: list[Message] = []
        for r in self.resources.values():
            self._unwait(r, agent)
            if agent in r.holders:
                r.holders.remove(agent)
                out.append(Message(Kind.RELEASE, agent, PROTOCOL, r.name, {"disabled": True}, time))
                if r.exclusive and not r.holders:
                    out += self._grant_next(r, time)
        return out
