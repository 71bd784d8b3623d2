"""AssemblyCellEnv: the cell MDP as a Gymnasium environment.

Observation: ``MultiDiscrete([N + 2, 4, ..., 4])``: the arm's location (0 home, 1..N the cells,
N+1 pack), then each cell's content (0 ``*``, 1 ``P``, 2 ``T``, 3 ``PT``). Action:
``Discrete(N + 2)``: moveTo(c_j) for j < N, then assemble, then clean. Reward: minus the
action's duration [s] from the motion model. An action that does nothing (moveTo the cell the
arm is over, assemble or clean away from a cell) leaves the state as it is and costs the
longest action of the cell; ``info["action_mask"]`` tells which actions do something. The
episode terminates when no piece is left and truncates at ``max_steps``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError
from lvibra.learning.mdp import invalid_cost, step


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
        model: Any = None,
    ) -> None:
        from lvibra.cell.spec import load_cell
        from lvibra.motion.build import build_motion_model

        if render_mode not in (None, "ansi"):
            raise LvibraError(f"render_mode {render_mode!r} is not supported; use None or 'ansi'")
        self.render_mode = render_mode
        if model is None:
            model = build_motion_model(load_cell(cell, rows, cols))
        self.model = model
        n = model.n_cells
        self.n_cells = n
        self.max_steps = max_steps or 10 * n + 10
        self.fixed_table = TableState.parse(table, model.rows, model.cols) if table else None
        self.invalid_cost_s = invalid_cost(model.move_s, model.assemble_s, model.clean_s)
        self.observation_space = spaces.MultiDiscrete([n + 2] + [4] * n)
        self.action_space = spaces.Discrete(n + 2)
        self._location = 0
        self._table = TableState(model.rows, model.cols, (0,) * n)  # type: ignore[arg-type]
        self._steps = 0

    def _observation(self) -> np.ndarray:
        return np.array([self._location, *(int(c) for c in self._table.cells)], dtype=np.int64)

    def action_mask(self) -> np.ndarray:
        """(N + 2,) True for the actions that do something in the current state."""
        mask = np.ones(self.n_cells + 2, dtype=np.int8)
        at_cell = 1 <= self._location <= self.n_cells
        if at_cell:
            mask[self._location - 1] = 0
        else:
            mask[self.n_cells :] = 0
        return mask

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self.action_mask(), "table": str(self._table)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at home over ``options["table"]``, the fixed table, or a random table with a
        piece drawn from the env's generator."""
        super().reset(seed=seed)
        table = (options or {}).get("table")
        if table is not None:
            self._table = TableState.parse(str(table), self.model.rows, self.model.cols)
        elif self.fixed_table is not None:
            self._table = self.fixed_table
        else:
            while True:
                code = int(self.np_random.integers(4**self.n_cells))
                self._table = TableState.decode(code, self.model.rows, self.model.cols)
                if not self._table.done:
                    break
        self._location = 0
        self._steps = 0
        return self._observation(), self._info()

    def step(self, action):
        """Execute one action; reward = -duration [s]."""
        if not self.action_space.contains(action):
            raise LvibraError(f"action {action!r} is outside Discrete({self.n_cells + 2})")
        location, table, seconds, valid = step(self.model, self._location, self._table, int(action))
        if not valid:
            seconds = self.invalid_cost_s
        self._location, self._table = location, table
        self._steps += 1
        terminated = table.done
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["duration_s"] = seconds
        info["valid"] = valid
        return self._observation(), -float(seconds), terminated, truncated, info

    def render(self) -> str | None:
        """The table and the arm's location as text (render_mode "ansi")."""
        if self.render_mode != "ansi":
            return None
        return f"arm at {self.model.locations[self._location]}, table {self._table}"
