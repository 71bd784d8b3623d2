"""The exact optimum: value iteration on the known, deterministic model.

Time mode is a shortest-path problem (every valid action costs time > 0 or empties a cell), so
value iteration from V = 0 at the terminal states converges in finitely many sweeps to the
minimum task time of every state. Paper mode is discounted; it converges geometrically and is
iterated to a tolerance.

Memory: the tables take about 26 bytes per state and action. The full 3x3 MDP (11 locations x
4^9 configurations x 11 actions = 31.7 M entries) needs about 0.8 GB; a 4x4 grid only fits for
start tables whose reachable configurations are few (:func:`solve_table`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.mdp import CellMDP, reachable_configs, time_mdp
from lvibra.motion.model import MotionModel


@dataclass(frozen=True)
class Solution:
    """Optimal values of an MDP."""

    mdp: CellMDP
    q: np.ndarray
    """(S, A) optimal action values (-inf for invalid actions)."""
    v: np.ndarray
    """(S,) optimal state values: minus the minimum task time [s] in time mode."""
    sweeps: int
    """Value-iteration sweeps until no value changed."""

    def greedy(self) -> np.ndarray:
        """(S,) an optimal action in every state (the lowest index among ties)."""
        return np.argmax(self.q, axis=1)


def value_iteration(mdp: CellMDP, gamma: float = 1.0, tolerance: float = 0.0, max_sweeps: int = 100_000) -> Solution:
    """Optimal Q and V of ``mdp`` (invalid actions excluded).

    With ``tolerance`` 0 it runs until a sweep changes no value at all (exact in time mode).
    """
    if not 0.0 <= gamma <= 1.0:
        raise ParameterError("gamma", f"= {gamma} must be in [0, 1]")
    live = ~mdp.terminal
    # From -inf, a state's value becomes finite the sweep after one of its successors' does:
    # in time mode the values are final after as many sweeps as the longest optimal plan has
    # steps (from 0 they would creep down around every loop instead).
    v = np.where(live, -np.inf, 0.0)
    q = np.full((mdp.n_states, mdp.n_actions), -np.inf)
    for sweep in range(1, max_sweeps + 1):
        q = np.where(mdp.valid, mdp.reward + gamma * v[mdp.next_state], -np.inf)
        new_v = np.where(live, q.max(axis=1), 0.0)
        finite = np.isfinite(new_v)
        same = np.array_equal(np.isfinite(v), finite)
        change = np.max(np.abs(new_v[finite] - v[finite]), initial=0.0) if same else np.inf
        v = new_v
        if change <= tolerance:
            q[mdp.terminal] = 0.0
            return Solution(mdp, q, v, sweep)
    raise LvibraError(f"value iteration did not converge in {max_sweeps} sweeps")


@dataclass(frozen=True)
class OptimalPlan:
    """The minimum-time action sequence from a start table."""

    total_s: float
    """Minimum task time [s]."""
    actions: tuple[int, ...]
    """Action indices in order."""
    states: tuple[int, ...]
    """States visited, start first."""
    mdp: CellMDP


def solve_table(model: MotionModel, table: TableState) -> OptimalPlan:
    """Minimum task time and an optimal action sequence for ``table``, the arm at home.

    Value iteration over the configurations reachable from ``table`` only, so sparse tables
    solve even on large grids.
    """
    mdp = time_mdp(model, reachable_configs(table))
    solution = value_iteration(mdp)
    return follow(solution, mdp.state(mdp.start_location, table))


def follow(solution: Solution, start: int, max_steps: int = 10_000) -> OptimalPlan:
    """The greedy (optimal) action sequence of ``solution`` from state ``start``."""
    mdp = solution.mdp
    greedy = solution.greedy()
    state = start
    actions: list[int] = []
    states = [start]
    total = 0.0
    while not mdp.terminal[state]:
        if len(actions) >= max_steps:
            raise LvibraError(f"the optimal plan did not finish in {max_steps} steps")
        a = int(greedy[state])
        actions.append(a)
        total += float(mdp.duration[state, a])
        state = int(mdp.next_state[state, a])
        states.append(state)
    return OptimalPlan(total, tuple(actions), tuple(states), mdp)
