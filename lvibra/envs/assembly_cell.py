"""AssemblyCellEnv: the cell MDP as a Gymnasium environment.

Observation: ``MultiDiscrete([L, 4, ..., 4])``: the arm's location in the :class:`Layout`'s
encoding (0 home, 1..N the cells, N+1 pack), then each cell's content (0 ``*``, 1 ``P``,
2 ``T``, 3 ``PT``). Action: ``Discrete(A)``: moveTo(c_j) for j < N, then assemble, then clean.
Reward: minus the action's duration [s] from the motion model. An action that does nothing
(moveTo the cell the arm is over, assemble or clean away from a cell) leaves the state as it is
and costs the longest action of the cell; ``info["action_mask"]`` tells which actions do
something. The episode terminates when no piece is left and truncates at ``max_steps`` (0: the
layout's step limit).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lvibra.cell.table import N_CONTENTS, Content, TableState
from lvibra.errors import ParameterError
from lvibra.learning.mdp import ActionTimes, step
from lvibra.motion.model import MotionModel


class AssemblyCellEnv(gym.Env):
    """The L-VIBRA assembly cell, time reward, for any Gymnasium-speaking agent."""

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        cell: str = "panda",
        rows: int | None = None,
        cols: int | None = None,
        max_steps: int = 0,
        table: str | None = None,
        render_mode: str | None = None,
        model: MotionModel | None = None,
    ) -> None:
        from lvibra.cell.spec import load_cell
        from lvibra.motion.build import build_motion_model

        if render_mode not in (None, "ansi"):
            raise ParameterError("render_mode", f"{render_mode!r} is not supported; use None or 'ansi'")
        self.render_mode = render_mode
        if model is None:
            model = build_motion_model(load_cell(cell, rows, cols))
        self.model = model
        self.layout = layout = model.layout
        self.n_cells = layout.n_cells
        self.max_steps = layout.steps_allowed(max_steps)
        self.fixed_table = TableState.parse(table, layout.rows, layout.cols) if table else None
        self.invalid_cost_s = ActionTimes.of(model).invalid_cost_s
        self.observation_space = spaces.MultiDiscrete([layout.n_locations] + [N_CONTENTS] * layout.n_cells)
        self.action_space = spaces.Discrete(layout.n_actions)
        self._location = layout.start_location
        self._table = TableState(layout.rows, layout.cols, (Content.EMPTY,) * layout.n_cells)
        self._steps = 0

    def _observation(self) -> np.ndarray:
        return np.array([self._location, *(int(c) for c in self._table.cells)], dtype=np.int64)

    def action_mask(self) -> np.ndarray:
        """(A,) int8: 1 for the actions that do something in the current state."""
        return self.layout.valid_mask(self._location).astype(np.int8)

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self.action_mask(), "table": str(self._table)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at home over ``options["table"]``, the fixed table, or a random table with a
        piece drawn from the env's generator."""
        super().reset(seed=seed)
        layout = self.layout
        table = (options or {}).get("table")
        if table is not None:
            self._table = TableState.parse(str(table), layout.rows, layout.cols)
        elif self.fixed_table is not None:
            self._table = self.fixed_table
        else:
            while True:
                code = int(self.np_random.integers(layout.n_configs))
                self._table = TableState.decode(code, layout.rows, layout.cols)
                if not self._table.done:
                    break
        self._location = layout.start_location
        self._steps = 0
        return self._observation(), self._info()

    def step(self, action):
        """Execute one action; reward = -duration [s]."""
        if not self.action_space.contains(action):
            raise ParameterError("action", f"{action!r} is outside Discrete({self.layout.n_actions})")
        result = step(self.model, self._location, self._table, int(action))
        seconds = result.seconds if result.valid else self.invalid_cost_s
        self._location, self._table = result.location, result.table
        self._steps += 1
        terminated = result.table.done
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["duration_s"] = seconds
        info["valid"] = result.valid
        return self._observation(), -float(seconds), terminated, truncated, info

    def render(self) -> str | None:
        """The table and the arm's location as text (render_mode "ansi")."""
        if self.render_mode != "ansi":
            return None
        return f"arm at {self.layout.locations[self._location]}, table {self._table}"
