"""Gymnasium environments. Importing this module registers ``lvibra/AssemblyCell-v0``."""

import gymnasium as gym

from lvibra.envs.assembly_cell import AssemblyCellEnv

ENV_ID = "lvibra/AssemblyCell-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="lvibra.envs.assembly_cell:AssemblyCellEnv")

__all__ = ["ENV_ID", "AssemblyCellEnv"]
