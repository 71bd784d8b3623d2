"""The camera agent: reads the table (the shared camera) into every agent's world model."""

from __future__ import annotations

from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import CAMERA
from lvibra.society.cell import CellState
from lvibra.society.messages import Kind


class CameraAgent(AutonomousAgent):
    """Reads the table into every agent's world model (INFORM "table")."""

    def __init__(self, cell: CellState) -> None:
        super().__init__("camera", primitives={"look": lambda: cell.table})

    def look(self) -> None:
        """Take the camera, read the table, tell everyone, give the camera back."""
        self.request(CAMERA)
        table = self.primitives["look"]()
        self.communicator.send(Kind.INFORM, "*", table=table)
        self.release(CAMERA)
