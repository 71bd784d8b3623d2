"""The discrete-event cell simulation: the society runs the arm while people come in."""

from lvibra.sim.cell import CellSimulator, SimResult
from lvibra.sim.human import Human, Intrusion, intrusion_schedule, make_intrusion
from lvibra.sim.timeline import Event, HumanTrack, Timeline

__all__ = [
    "CellSimulator",
    "Event",
    "Human",
    "HumanTrack",
    "Intrusion",
    "SimResult",
    "Timeline",
    "intrusion_schedule",
    "make_intrusion",
]
