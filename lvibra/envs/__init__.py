"""Gymnasium and PettingZoo environments. Importing this module registers
``lvibra/AssemblyCell-v0`` (the single-arm Gymnasium env); the two-arm PettingZoo env is
:class:`TwoArmCellEnv` (PettingZoo has no registry)."""

import gymnasium as gym

from lvibra.envs.assembly_cell import AssemblyCellEnv
from lvibra.envs.two_arm import TwoArmCellEnv

ENV_ID = "lvibra/AssemblyCell-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="lvibra.envs.assembly_cell:AssemblyCellEnv")

__all__ = ["ENV_ID", "AssemblyCellEnv", "TwoArmCellEnv"]
