"""The authority structure: the priority of every agent on every resource.

In the assembly domain the collision-avoidance agent always has the highest priority on the
manipulator. VIBRA's fixed structure ranks cleaning above assembly; L-VIBRA's dynamic one lets
the control agent decide, per decision, which of the two outranks the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from lvibra.errors import LvibraError, ParameterError

MANIPULATOR = "manipulator"
"""The exclusive resource: the arm (``manipulator.<arm>`` for each of several arms)."""
CAMERA = "camera"
"""The shared resource: the camera over the table."""


class Authority(StrEnum):
    """Who decides between cleaning and assembly. The string is its name in files and options."""

    FIXED = "fixed"
    """VIBRA: collision > cleaning > assembly, always (trash is cleaned before assembly)."""
    DYNAMIC = "dynamic"
    """L-VIBRA: collision first; the control agent's policy ranks cleaning and assembly per
    decision."""

    @classmethod
    def parse(cls, value: Authority | str) -> Authority:
        """``value`` as an Authority (the member or its string); ParameterError otherwise."""
        try:
            return cls(value)
        except ValueError:
            choices = " or ".join(a.value for a in cls)
            raise ParameterError("authority", f"{value!r} is unknown; use {choices}") from None


@dataclass
class AuthorityStructure:
    """resource -> agent -> priority (higher wins). Agents absent from a resource have none."""

    levels: dict[str, dict[str, int]] = field(default_factory=dict)

    def priority(self, resource: str, agent: str) -> int:
        """The priority of ``agent`` on ``resource``; -1 when it has no authority there."""
        return self.levels.get(resource, {}).get(agent, -1)

    def set(self, resource: str, agent: str, priority: int) -> None:
        """Give ``agent`` priority ``priority`` (>= 0) on ``resource``."""
        if priority < 0:
            raise LvibraError(f"priority {priority} of {agent} on {resource} must be >= 0")
        self.levels.setdefault(resource, {})[agent] = priority

    def outranks(self, resource: str, a: str, b: str) -> bool:
        """True when ``a`` has strictly higher authority than ``b`` on ``resource``."""
        return self.priority(resource, a) > self.priority(resource, b)

    def ranking(self, resource: str) -> list[str]:
        """Agents on ``resource``, highest authority first (ties by name)."""
        table = self.levels.get(resource, {})
        return sorted(table, key=lambda a: (-table[a], a))


def fixed_authority() -> AuthorityStructure:
    """VIBRA: collision > cleaning > assembly on the manipulator; every agent on the camera."""
    s = AuthorityStructure()
    for agent, level in (("collision", 3), ("cleaning", 2), ("assembly", 1)):
        s.set(MANIPULATOR, agent, level)
    for agent in ("collision", "cleaning", "assembly", "camera", "control"):
        s.set(CAMERA, agent, 0)
    return s


def manipulator_of(arm: str) -> str:
    """The resource of the arm named ``arm``: ``manipulator.<arm>`` in a cell with several
    arms, the ``manipulator`` of the paper for a one-arm cell's arm (named "")."""
    return f"{MANIPULATOR}.{arm}" if arm else MANIPULATOR


def is_manipulator(resource: str) -> bool:
    """True for the arm of a single-arm cell and for each arm of a shared one."""
    return resource == MANIPULATOR or resource.startswith(MANIPULATOR + ".")


def team_authority(arms: tuple[str, ...]) -> AuthorityStructure:
    """Several arms: on each arm's manipulator, collision > that arm's cleaning > its assembly
    and its control agent (who takes the arm only to move it home, out of the other's way);
    every agent on the camera. Who works next is the control agents' decision, not a rank."""
    s = AuthorityStructure()
    for arm in arms:
        for agent, level in (("collision", 3), (f"cleaning.{arm}", 2), (f"assembly.{arm}", 1), (f"control.{arm}", 1)):
            s.set(manipulator_of(arm), agent, level)
    for agent in ("collision", "camera", *(f"{role}.{arm}" for arm in arms for role in ("cleaning", "assembly", "control"))):
        s.set(CAMERA, agent, 0)
    return s
