"""The collision-avoidance agent: it watches the separation between each arm and people and
takes that arm's manipulator (rule 2: it outranks everyone) when a person comes within reach of
the protective separation distance S_p; it gives the arm back when nobody is in the cell.

Its primitive agents are sensors: one per manipulator measures the separation
(:class:`Proximity`, or None with nobody in the cell; ``sense`` for the one arm of a single-arm
cell) and ``present`` tells whether a person is in the cell. Whoever runs the cell supplies
them (the simulator's monitors) and calls the agent at every control tick; the decision is the
agent's. In a cell with several arms it also takes every manipulator at once when two arms come
too close to each other (:meth:`CollisionAgent.protect`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import MANIPULATOR


@dataclass(frozen=True)
class Proximity:
    """What the collision agent senses at a control tick with a person in the cell."""

    distance: float
    """d, the distance between the robot's links and the person [m]."""
    protective: float
    """S_p of the arm as it moves now [m]."""
    threshold: float
    """The separation the arm needs to go on for one more tick: S_p plus how much the person
    and the arm can close in before the next tick [m]."""
    moving: bool
    """True when the arm is inside a task motion (not at its ends, not dwelling)."""

    @property
    def too_close(self) -> bool:
        """True when the arm must stop now."""
        return self.distance <= self.threshold


class CollisionAgent(AutonomousAgent):
    """Stops an arm when a person comes within reach of S_p, releases it when they have gone."""

    def __init__(self, sense: Callable[[], Proximity | None] | Mapping[str, Callable[[], Proximity | None]],
                 present: Callable[[], bool]) -> None:
        sensors = {MANIPULATOR: sense} if callable(sense) else dict(sense)
        super().__init__("collision", primitives={"present": present,
                                                  **{_sensor(r): f for r, f in sensors.items()}})
        self.stops = 0
        """How often it has taken an arm."""

    def watch(self, manipulator: str = MANIPULATOR) -> Proximity | None:
        """A control tick of a working arm: sense; when the person is too close take the arm
        (rule 2). Returns the measurement that made it stop, None while the arm may go on."""
        proximity: Proximity | None = self.primitives[_sensor(manipulator)]()
        if proximity is None or not proximity.too_close:
            return None
        self.world.update({"human_near": True, "separation_m": proximity.distance})
        self.request(manipulator)
        self.stops += 1
        return proximity

    def hold(self, manipulator: str = MANIPULATOR) -> bool:
        """A control tick of a stopped arm: True while a person is in the cell; once nobody is,
        give the arm back (the interrupted worker gets it again) and return False."""
        if self.primitives["present"]():
            return True
        self.world.update({"human_near": False})
        self.release(manipulator)
        return False

    def protect(self, manipulators: list[str], distance: float) -> None:
        """Two arms came within ``distance`` [m] of each other, closer than they ever should:
        take every manipulator (a protective stop; only an operator clears it)."""
        self.world.update({"arms_too_close": True, "arm_separation_m": distance})
        for manipulator in manipulators:
            self.request(manipulator)
        self.stops += 1


def _sensor(manipulator: str) -> str:
    """The primitive that senses the people near ``manipulator``."""
    return "sense" if manipulator == MANIPULATOR else f"sense {manipulator}"
