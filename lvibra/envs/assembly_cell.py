"""AssemblyCellEnv: the cell MDP as a Gymnasium environment.

Observation: ``MultiDiscrete([L, 4, ..., 4])``: the arm's location in the :class:`Layout`'s
encoding (0 home, 1..N the cells, N+1 pack), then each cell's content (0 ``*``, 1 ``P``,
2 ``T``, 3 ``PT``). Action: ``Discrete(A)``: moveTo(c_j) for j < N, then assemble, then clean.
Reward: minus the action's duration [s] from the motion model. An action that does nothing
(moveTo the cell the arm is over, assemble or clean away from a cell) leaves the state as it is
and costs the longest action of the cell; :meth:`AssemblyCellEnv.action_masks` (and
``info["action_mask"]``) tell which actions do something. The episode terminates when no piece
is left. The class never truncates: as with Gymnasium's own Taxi, the cut-off is the
``TimeLimit`` wrapper's, which ``gymnasium.make`` adds with the registered
``max_episode_steps`` (see :attr:`AssemblyCellEnv.min_time_limit` for how long it must be).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lvibra.cell.table import N_CONTENTS, Content, TableState
from lvibra.envs.top_view import TopView
from lvibra.errors import ParameterError
from lvibra.learning.mdp import ActionTimes, step
from lvibra.learning.solvers.closed_form import closed_form_plan
from lvibra.motion.model import MotionModel

RENDER_MODES = ("ansi", "rgb_array")


class AssemblyCellEnv(gym.Env):
    """The L-VIBRA assembly cell, time reward, for any Gymnasium-speaking agent."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}  # noqa: RUF012 (gymnasium.Env's own attribute)

    def __init__(
        self,
        cell: str = "panda",
        rows: int | None = None,
        cols: int | None = None,
        table: str | None = None,
        render_mode: str | None = None,
        model: MotionModel | None = None,
    ) -> None:
        from lvibra.cell.spec import load_cell
        from lvibra.motion.build import build_motion_model

        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ParameterError("render_mode", f"{render_mode!r} is not supported; use None, "
                                 + ", ".join(repr(m) for m in RENDER_MODES))
        self.render_mode = render_mode
        spec = None
        if model is None:
            spec = load_cell(cell, rows, cols)
            model = build_motion_model(spec)
        self.model = model
        self._spec = spec
        self._view: TopView | None = None
        self.layout = layout = model.layout
        self.n_cells = layout.n_cells
        self.fixed_table = TableState.parse(table, layout.rows, layout.cols) if table else None
        times = ActionTimes.of(model)
        self.invalid_cost_s = times.invalid_cost_s
        self.min_time_limit = _min_time_limit(model, times)
        self.observation_space = spaces.MultiDiscrete([layout.n_locations] + [N_CONTENTS] * layout.n_cells)
        self.action_space = spaces.Discrete(layout.n_actions)
        self._location = layout.start_location
        self._table = TableState(layout.rows, layout.cols, (Content.EMPTY,) * layout.n_cells)

    def _observation(self) -> np.ndarray:
        return np.array([self._location, *(int(c) for c in self._table.cells)], dtype=np.int64)

    def action_masks(self) -> np.ndarray:
        """(A,) bool: True for the actions that do something in the current state (the method
        sb3-contrib's MaskablePPO and ``get_action_masks`` look for)."""
        return self.layout.valid_mask(self._location)

    def action_mask(self) -> np.ndarray:
        """(A,) int8: :meth:`action_masks` as 0/1, as ``info["action_mask"]`` carries it
        (Gymnasium's Taxi convention)."""
        return self.action_masks().astype(np.int8)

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
        return self._observation(), self._info()

    def step(self, action):
        """Execute one action; reward = -duration [s]. Never truncates (the TimeLimit does)."""
        if not self.action_space.contains(action):
            raise ParameterError("action", f"{action!r} is outside Discrete({self.layout.n_actions})")
        result = step(self.model, self._location, self._table, int(action))
        seconds = result.seconds if result.valid else self.invalid_cost_s
        self._location, self._table = result.location, result.table
        info = self._info()
        info["duration_s"] = seconds
        info["valid"] = result.valid
        return self._observation(), -float(seconds), result.table.done, False, info

    def render(self) -> str | np.ndarray | None:
        """``"ansi"``: the arm's location and the table as text; ``"rgb_array"``: (H, W, 3)
        uint8, the cell seen from above (:class:`TopView`); None without a render mode."""
        if self.render_mode == "ansi":
            return f"arm at {self.layout.locations[self._location]}, table {self._table}"
        if self.render_mode == "rgb_array":
            return self.top_view.draw(self._location, self._table)
        return None

    @property
    def top_view(self) -> TopView:
        """The picture ``render`` draws on, built on first use."""
        if self._view is None:
            self._view = TopView.of(self.model, self._spec)
        return self._view


def _min_time_limit(model: MotionModel, times: ActionTimes) -> int:
    """The fewest steps K such that any K steps cost more than the slowest optimal task (every
    cell PT, from home): under a TimeLimit of K or more, running out the clock never beats
    finishing, even for a learner that treats the cut-off as the end."""
    layout = model.layout
    slowest = closed_form_plan(model, TableState(layout.rows, layout.cols, (Content.PIECE_TRASH,) * layout.n_cells))
    valid = layout.valid_masks()
    cheapest = float(np.min(np.where(valid[:, :layout.n_cells], times.move_s, np.inf)))
    cheapest = min(cheapest, *(float(np.min(s)) for s in (times.assemble_s, times.assemble_fail_s, times.clean_s)))
    return math.floor(slowest.total_s / cheapest) + 1
