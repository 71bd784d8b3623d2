"""SharedCellParallelEnv: the game of a shared cell's arms as a PettingZoo ParallelEnv, for any
number of arms.

The game is turn-based (one arm decides at a time, :meth:`Team.turn`), so one parallel step is
one decision: every live agent hands in an action, the arm on turn takes its own, and every
other agent's is ignored (its ``action_mask`` is all zeros, as in :class:`SharedCellEnv`, whose
rules, observations, rewards, terminations, truncations and infos this env reports unchanged).
When the episode ends, every agent ends at once: ``agents`` is empty after that step.
"""

from __future__ import annotations

from typing import Any, ClassVar

from gymnasium import spaces
from pettingzoo import ParallelEnv  # type: ignore[import-untyped]  # PettingZoo has no py.typed

from lvibra.envs.shared_cell import Observation, SharedCellEnv
from lvibra.errors import LvibraError, ParameterError
from lvibra.task.game import Team


class SharedCellParallelEnv(ParallelEnv[str, Observation, int]):
    """The arms of one table as a ParallelEnv: one decision per step (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "lvibra_shared_cell_parallel_v0", "render_modes": ["ansi"]}

    def __init__(self, cell: str = "panda2", rows: int | None = None, cols: int | None = None,
                 max_decisions: int = 0, table: str | None = None, render_mode: str | None = None,
                 team: Team | None = None) -> None:
        """The arguments of :class:`SharedCellEnv`."""
        self.turns = SharedCellEnv(cell, rows, cols, max_decisions, table, render_mode, team)
        """The turn-based env this one steps."""
        self.render_mode = render_mode
        self.possible_agents = self.turns.possible_agents[:]
        self.agents: list[str] = []

    @property
    def team(self) -> Team:
        """The game."""
        return self.turns.team

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """As :meth:`SharedCellEnv.observation_space` (the same object)."""
        return self.turns.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """As :meth:`SharedCellEnv.action_space` (the same object)."""
        return self.turns.action_space(agent)

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """As :meth:`SharedCellEnv.reset`; returns every agent's observation and info."""
        self.turns.reset(seed, options)
        self.agents = self.turns.agents[:]
        return self._observations(), {a: dict(self.turns.infos[a]) for a in self.agents}

    def step(self, actions: dict[str, int]) -> tuple[dict[str, Observation], dict[str, float], dict[str, bool],
                                                      dict[str, bool], dict[str, dict[str, Any]]]:
        """The arm on turn takes ``actions[arm]`` (the others' are ignored); time runs until an
        arm may decide again. Returns observations, rewards (minus the seconds that passed, for
        every agent), terminations, truncations and infos of every agent live before the step."""
        if not self.agents:
            raise LvibraError("the episode is over (every agent has ended); call reset()")
        turns = self.turns
        agent = turns.agent_selection
        live = self.agents[:]
        if turns.terminations[agent] or turns.truncations[agent]:  # it ended at reset: nothing to do
            rewards = dict.fromkeys(live, 0.0)
        else:
            if agent not in actions:
                raise ParameterError("actions", f"have none for {agent}, the arm on turn "
                                                f"(given: {', '.join(sorted(actions)) or 'none'})")
            turns.step(actions[agent])
            rewards = {a: float(turns.rewards[a]) for a in live}
        observations = self._observations()
        terminations = {a: bool(turns.terminations[a]) for a in live}
        truncations = {a: bool(turns.truncations[a]) for a in live}
        infos = {a: dict(turns.infos[a]) for a in live}
        if any(terminations.values()) or any(truncations.values()):
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self) -> dict[str, Observation]:
        return {a: self.turns.observe(a) for a in self.agents}

    def state(self) -> Any:
        """As :meth:`SharedCellEnv.state`."""
        return self.turns.state()

    def render(self) -> str | None:
        """As :meth:`SharedCellEnv.render`."""
        return self.turns.render()

    def close(self) -> None:
        """Nothing to release."""
