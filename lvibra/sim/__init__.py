"""The cell simulation's parts: the human model and the timeline (the event loop comes next)."""

from lvibra.sim.human import Human, Intrusion, intrusion_schedule
from lvibra.sim.timeline import Event, HumanTrack, Timeline

__all__ = ["Event", "Human", "HumanTrack", "Intrusion", "Timeline", "intrusion_schedule"]
