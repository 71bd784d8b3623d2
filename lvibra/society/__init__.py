"""The VIBRA society (paper section 3): agents, messages, authority, the resource protocol."""

from lvibra.society.agent import RULES, AutonomousAgent, Communicator, WorldModel
from lvibra.society.authority import (
    CAMERA,
    MANIPULATOR,
    Authority,
    AuthorityStructure,
    fixed_authority,
)
from lvibra.society.camera import CameraAgent
from lvibra.society.cell import CellState
from lvibra.society.collision import CollisionAgent, Proximity
from lvibra.society.control import ControlAgent
from lvibra.society.messages import Kind, Message, Postbox
from lvibra.society.resources import ResourceManager
from lvibra.society.society import Society, SpecialAgent
from lvibra.society.workers import Work, WorkerAgent

__all__ = [
    "CAMERA",
    "MANIPULATOR",
    "RULES",
    "Authority",
    "AuthorityStructure",
    "AutonomousAgent",
    "CameraAgent",
    "CellState",
    "CollisionAgent",
    "Communicator",
    "ControlAgent",
    "Kind",
    "Message",
    "Postbox",
    "Proximity",
    "ResourceManager",
    "Society",
    "SpecialAgent",
    "Work",
    "WorkerAgent",
    "WorldModel",
    "fixed_authority",
]
