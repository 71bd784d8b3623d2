"""Gymnasium and PettingZoo environments. Importing this module registers
``lvibra/AssemblyCell-v0`` (the single-arm Gymnasium env) with a ``TimeLimit`` of
:data:`MAX_EPISODE_STEPS`; the PettingZoo envs of a cell of several arms are
:class:`SharedCellEnv` (AEC) and :class:`SharedCellParallelEnv` (parallel; PettingZoo has no
registry).

Gymnasium 1.x reads no plugin entry points, so a process that has not imported this module
(a fresh ``SubprocVecEnv`` worker, a command-line tool given an id) makes the env with the id
that names its module, :data:`MAKE_ID`: ``gymnasium.make("lvibra.envs:lvibra/AssemblyCell-v0")``
imports ``lvibra.envs`` first.
"""

import gymnasium as gym

from lvibra.envs.assembly_cell import AssemblyCellEnv
from lvibra.envs.shared_cell import SharedCellEnv
from lvibra.envs.shared_parallel import SharedCellParallelEnv

ENV_ID = "lvibra/AssemblyCell-v0"
MAKE_ID = f"lvibra.envs:{ENV_ID}"
"""The id for ``gymnasium.make`` in a process that has not imported lvibra.envs."""
MAX_EPISODE_STEPS = 100
"""The registered TimeLimit [steps], for the registered default cell (panda, its file's 2x2
grid): above that cell's ``AssemblyCellEnv.min_time_limit`` (77), so no cut-off episode costs
less than finishing would. Another cell or grid passes its own ``max_episode_steps``."""

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="lvibra.envs.assembly_cell:AssemblyCellEnv",
                 max_episode_steps=MAX_EPISODE_STEPS)

__all__ = ["ENV_ID", "MAKE_ID", "MAX_EPISODE_STEPS", "AssemblyCellEnv", "SharedCellEnv", "SharedCellParallelEnv"]
