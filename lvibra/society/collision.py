"""The collision-avoidance agent: it watches the separation between the arm and people and
takes the manipulator (rule 2: it outranks everyone) when a person comes within reach of the
protective separation distance S_p; it gives the arm back when nobody is in the cell.

Its primitive agents are sensors: ``sense`` measures the separation (:class:`Proximity`, or
None with nobody in the cell) and ``present`` tells whether a person is in the cell. Whoever
runs the cell supplies them (the simulator's monitor) and calls the agent at every control
tick; the decision is the agent's.
"""

from __future__ import annotations

from collections.abc import Callable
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
    """Stops the arm when a person comes within reach of S_p, releases it when they have gone."""

    def __init__(self, sense: Callable[[], Proximity | None], present: Callable[[], bool]) -> None:
        super().__init__("collision", primitives={"sense": sense, "present": present})
        self.stops = 0
        """How often it has taken the arm."""

    def watch(self) -> Proximity | None:
        """A control tick of the working arm: sense; when the person is too close take the arm
        (rule 2). Returns the measurement that made it stop, None while the arm may go on."""
        proximity: Proximity | None = self.primitives["sense"]()
        if proximity is None or not proximity.too_close:
            return None
        self.world.update({"human_near": True, "separation_m": proximity.distance})
        self.request(MANIPULATOR)
        self.stops += 1
        return proximity

    def hold(self) -> bool:
        """A control tick of the stopped arm: True while a person is in the cell; once nobody
        is, give the arm back (the interrupted worker gets it again) and return False."""
        if self.primitives["present"]():
            return True
        self.world.update({"human_near": False})
        self.release(MANIPULATOR)
        return False
