"""The VIBRA society (paper section 3): agents, messages, authority, the resource protocol."""

from lvibra.society.agent import RULES, AutonomousAgent, Communicator, WorldModel
from lvibra.society.agents import (
    CameraAgent,
    CellState,
    CollisionAgent,
    ControlAgent,
    Job,
    WorkerAgent,
)
from lvibra.society.authority import (
    CAMERA,
    MANIPULATOR,
    AuthorityStructure,
    fixed_authority,
)
from lvibra.society.messages import Kind, Message
from lvibra.society.resources import ResourceManager
from lvibra.society.society import Society, SpecialAgent

__all__ = [
    "CAMERA",
    "MANIPULATOR",
    "RULES",
    "AuthorityStructure",
    "AutonomousAgent",
    "CameraAgent",
    "CellState",
    "CollisionAgent",
    "ControlAgent",
    "Job",
    "Communicator",
    "Kind",
    "Message",
    "ResourceManager",
    "Society",
    "SpecialAgent",
    "WorkerAgent",
    "WorldModel",
    "fixed_authority",
]
