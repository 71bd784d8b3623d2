"""SharedCellEnv: the game of a shared cell's arms (:mod:`lvibra.task.game`) as a PettingZoo
AEC environment, for any number of arms (:mod:`lvibra.envs.shared_parallel` is its parallel form).

Agents: the shared cell's arms, ``"west"`` and ``"east"`` for panda2, and ``"south"`` too for
panda3 (:attr:`Team.names`). Decisions are asynchronous, so the env is an AEC env:
``agent_selection`` is the arm that is free to decide now (:meth:`Team.turn`; the first arm when
several are free at once). Every rule is the game's: the env only calls :meth:`Team.mask` and
:meth:`Team.step`.

Observation, per agent: ``Dict(observation=Box(0, high, (N + 4 M,), float32),
action_mask=Box(0, 1, (N + 4,), int8))`` on a grid of N cells worked by M arms.

* ``observation``: each cell's content (0 ``*``, 1 ``P``, 2 ``T``, 3 ``PT``; high 3), then,
  first for the observing arm and then for each other arm in the cell file's order: its location (0 home, 1..N the cells,
  N + 1 pack, where its current activity ends; high N + 1), its activity (the
  :class:`~lvibra.motion.conflicts.Activities` encoding, a rest when idle; high L + L*N + 3N - 1
  with L = N + 2 locations), the time that activity still runs [s] (high: the longest activity
  of any arm, :attr:`SharedCellEnv.longest_s`) and whether it waits (0/1).
* ``action_mask``: 1 for the actions the game allows the arm now; all zeros for every arm that
  is not on turn, and for all once the episode has ended.

Action: ``Discrete(N + 4)``: move to cell j (j < N), assemble (N), clean (N + 1), go home
(N + 2), wait (N + 3). An action outside the mask raises :class:`ParameterError` and changes
nothing.

Reward: cooperative and shared: after each decision every agent gets minus the time [s] that
passed until an arm may decide again (0 when another arm decides at the same instant). The
sum over an episode that terminates is minus the makespan [s], the time the last piece is
packed.

Termination: no piece is left (every agent). Truncation (every agent): ``max_decisions``
decisions were taken (waits count; 0: :meth:`Team.decision_limit`, as
:func:`~lvibra.task.play.run`), or the arm on turn may do nothing at all (a deadlock of
the arms' conflicts). Then each agent takes its last step with ``None`` (PettingZoo's dead
step). ``infos[agent]``: ``table`` (now), ``start`` (the episode's start table), ``elapsed_s``
and ``decisions``; when the episode ends also ``makespan_s`` (the time of the end [s]; when
truncated, the time it stopped) and ``reason`` ("" when terminated).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv  # type: ignore[import-untyped]  # PettingZoo has no py.typed
from pettingzoo.utils.wrappers import OrderEnforcingWrapper  # type: ignore[import-untyped]

from lvibra.cell.table import N_CONTENTS, TableState
from lvibra.errors import LvibraError, ParameterError
from lvibra.task.build import build_team
from lvibra.task.game import GameState, Team

Observation = dict[str, np.ndarray]


class SharedCellEnv(AECEnv[str, Observation, int]):
    """The arms of one table, one shared time reward, for any PettingZoo-speaking learner."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "lvibra_shared_cell_v0", "render_modes": ["ansi"], "is_parallelizable": False}

    def __init__(
        self,
        cell: str = "panda2",
        rows: int | None = None,
        cols: int | None = None,
        max_decisions: int = 0,
        table: str | None = None,
        render_mode: str | None = None,
        team: Team | None = None,
    ) -> None:
        """Build (or take ``team``, then ``cell`` is ignored) the game of a shared cell."""
        from lvibra.cell.shared import load_shared_cell

        super().__init__()
        if render_mode not in (None, "ansi"):
            raise ParameterError("render_mode", f"{render_mode!r} is not supported; use None or 'ansi'")
        if not isinstance(max_decisions, int) or max_decisions < 0:
            raise ParameterError("max_decisions",
                                 f"= {max_decisions!r} must be an integer >= 0 (0: the game's decision limit)")
        if team is None:
            team = build_team(load_shared_cell(cell, rows, cols))
        elif not all(hasattr(team, a) for a in ("names", "layout", "mask", "step")):  # a Team, or one that plays as it
            raise ParameterError("team", f"must be a Team (lvibra.build_team(lvibra.load_shared_cell(...))), "
                                         f"not {type(team).__name__}")
        elif (rows not in (None, team.layout.rows)) or (cols not in (None, team.layout.cols)):
            raise ParameterError("rows", f"x cols = {rows}x{cols} differ from the team's grid "
                                 f"{team.layout.rows}x{team.layout.cols}; leave them out with team=")
        self.render_mode = render_mode
        self.team = team
        layout = team.layout
        self.n_cells = n = layout.n_cells
        self.max_decisions = self.team.decision_limit(max_decisions)
        self.fixed_table = TableState.parse(table, layout.rows, layout.cols) if table else None
        self.possible_agents = list(team.names)
        self._index = {name: k for k, name in enumerate(self.possible_agents)}
        # The longest activity of any arm [s]: no activity has more time left than this.
        self.longest_s = team.seconds(int(team.durations.max()))
        arm_high = [layout.n_locations - 1, team.activities.n - 1, self.longest_s, 1]
        high = np.array([N_CONTENTS - 1] * n + arm_high * team.n_arms, dtype=np.float32)
        # One space object per agent, returned as is: PettingZoo seeds spaces by identity.
        self.observation_spaces = {a: spaces.Dict({
            "observation": spaces.Box(np.zeros_like(high), high, dtype=np.float32),
            "action_mask": spaces.Box(0, 1, (team.n_actions,), dtype=np.int8),
        }) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(team.n_actions) for a in self.possible_agents}
        self._rng = np.random.default_rng()
        self._skip_agent_selection: str | None = None

    # --- spaces ---------------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """The Dict space of ``agent``'s observation (see the module docstring)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """``Discrete(N + 4)``."""
        return self.action_spaces[agent]

    # --- the game -------------------------------------------------------------------------

    @property
    def game_state(self) -> GameState:
        """The game's state now (for a planner such as :func:`~lvibra.learning.solvers.team_plan.greedy`)."""
        return self._state

    @property
    def start_table(self) -> TableState:
        """The table the episode started from."""
        return self._start

    @property
    def elapsed_s(self) -> float:
        """Time since the episode started [s]."""
        return self.team.seconds(self._ticks)

    def _on_turn(self, agent: str) -> bool:
        """Whether ``agent`` decides now: it is selected and the episode still runs."""
        return (agent == self.agent_selection and agent in self.terminations
                and not (self.terminations[agent] or self.truncations[agent]))

    def observe(self, agent: str) -> Observation:
        """``agent``'s view: the table, itself, then the other arms, and its action mask."""
        team, state = self.team, self._state
        k = self._index[agent]
        values: list[float] = [float(c) for c in state.table]
        for arm in (state.arms[k], *(a for j, a in enumerate(state.arms) if j != k)):
            values += [float(arm.location), float(arm.activity), team.seconds(arm.left), float(arm.waiting)]
        mask = np.zeros(team.n_actions, dtype=np.int8)
        if self._on_turn(agent):
            mask[:] = team.mask(state, k)
        return {"observation": np.array(values, dtype=np.float32), "action_mask": mask}

    def state(self) -> np.ndarray:
        """The global view (N + 4 M,) float32: the table, then each arm in order, encoded as in
        the observation."""
        return self.observe(self.possible_agents[0])["observation"]

    # --- episodes -------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Every arm at home over ``options["table"]`` (``"P,T;PT,*"`` or a TableState), the
        constructor's table, or a random table with at least one piece drawn from the env's
        generator (``seed`` re-seeds it; otherwise it carries on). Other option keys are
        ignored. A start table without a piece terminates at once (makespan 0 s)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        layout = self.team.layout
        table = (options or {}).get("table")
        if table is not None:
            start = TableState.parse(str(table), layout.rows, layout.cols)
        elif self.fixed_table is not None:
            start = self.fixed_table
        else:
            start = TableState.random(layout.rows, layout.cols, self._rng)
        self._start = start
        self._state = self.team.start(start)
        self._ticks = 0
        self._decisions = 0
        self.agents = self.possible_agents[:]
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self._skip_agent_selection = None
        self.agent_selection = self.agents[0]
        self._conclude(actor=self.agent_selection)

    def step(self, action: int | None) -> None:
        """The selected arm takes ``action``; time runs until an arm may decide again. Every
        agent's reward: minus the seconds that passed. A dead agent steps with ``None``."""
        if not getattr(self, "agents", None):
            raise LvibraError("the episode is over (every agent took its last step); call reset()")
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        team = self.team
        if action is None or not self.action_spaces[agent].contains(action):
            raise ParameterError("action", f"{action!r} is outside Discrete({team.n_actions})")
        action = int(action)
        mask = team.mask(self._state, self._index[agent])
        if not mask[action]:
            allowed = ", ".join(f"{a} ({team.action_name(int(a))})" for a in np.flatnonzero(mask))
            raise ParameterError("action", f"{action} ({team.action_name(action)}) is not allowed for {agent} "
                                 f"now; allowed: {allowed}")
        # The agent has read its reward so far with last(); what follows is new.
        self._cumulative_rewards[agent] = 0.0
        self._state, ticks = team.step(self._state, action)
        self._ticks += ticks
        self._decisions += 1
        reward = -team.seconds(ticks) if ticks else 0.0  # 0.0, not -0.0, when no time passed
        self.rewards = dict.fromkeys(self.agents, reward)
        self._accumulate_rewards()
        self._conclude(actor=agent)

    def _conclude(self, actor: str) -> None:
        """Select the arm on turn and set terminations, truncations and infos."""
        team, state = self.team, self._state
        turn = team.turn(state)
        reason = ""
        if team.done(state):
            self.terminations = dict.fromkeys(self.agents, True)
        else:
            # Team.step stops where an arm may decide, or at the end: some arm is on turn.
            assert turn is not None, "the game left no arm free before the task was done"
            reason = team.stop_reason(state, self._decisions, self.max_decisions)
            self.truncations = dict.fromkeys(self.agents, bool(reason))
        # When the task is done no arm may be free; the actor then sees the end first.
        self.agent_selection = team.names[turn] if turn is not None else actor
        info: dict[str, Any] = {"table": str(team.table_of(state)), "start": str(self._start),
                                "elapsed_s": self.elapsed_s, "decisions": self._decisions}
        if team.done(state) or reason:
            info.update(makespan_s=self.elapsed_s, reason=reason)
        self.infos = {a: dict(info) for a in self.agents}

    # --- output ---------------------------------------------------------------------------

    def render(self) -> str | None:
        """One line (render_mode "ansi"): the time [s], the table and what each arm does."""
        if self.render_mode != "ansi":
            return None
        team, state = self.team, self._state
        parts = [f"t {self.elapsed_s:.3f} s", f"table {team.table_of(state)}"]
        for name, arm in zip(team.names, state.arms):
            if arm.left > 0:
                doing = f"{team.activities.name(arm.activity)}, {team.seconds(arm.left):.3f} s left"
            else:
                doing = f"at {team.layout.locations[arm.location]}" + (", waiting" if arm.waiting else "")
            parts.append(f"{name}: {doing}")
        return " | ".join(parts)

    def close(self) -> None:
        """Nothing to release: the env holds no window, file or process."""


def env(**kwargs: Any) -> AECEnv[str, Observation, int]:
    """A :class:`SharedCellEnv` (keyword arguments as its constructor) in PettingZoo's
    OrderEnforcingWrapper, which refuses step, observe and render before reset."""
    return OrderEnforcingWrapper(SharedCellEnv(**kwargs))
