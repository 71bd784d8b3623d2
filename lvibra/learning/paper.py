"""Table 1 of the paper: Q-learning on the two-cell abstract grid of section 6.

The paper gives the learned Q-values of four actions in three states, the arm over the first
cell, but not the discount factor. It follows from two entries that every reading of the
shaping agrees on: assemble at P earns +1 and ends the task, so Q([P,T], assemble) = 1.00; clean
at PT earns +1 and leads to [P,T] with the arm still over the first cell, so
Q([PT,T], clean) = 1 + gamma * 1.00 = 1.90, hence gamma = 0.90.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.table import TableState
from lvibra.learning.mdp import paper_mdp
from lvibra.learning.modes import Reward, ShapingName, choose
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular.config import config_for
from lvibra.learning.tabular.reference import run_reference
from lvibra.learning.tabular.state import TrainState

GRID = Layout(1, 2, stations=False)
"""The paper's two-cell abstract grid."""
ACTIONS = ("assemble", "clean", "move_to_first", "move_to_last")
ACTION_INDEX = {"move_to_first": GRID.move_action(0), "move_to_last": GRID.move_action(GRID.n_cells - 1),
                "assemble": GRID.assemble_action, "clean": GRID.clean_action}
"""Table 1's action names and their indices."""
PAPER_TABLE1 = {
    "P,T": {"assemble": 1.00, "clean": 0.89, "move_to_first": -0.10, "move_to_last": 0.81},
    "PT,T": {"assemble": 0.70, "clean": 1.90, "move_to_first": 0.69, "move_to_last": 1.49},
    "T,P": {"assemble": 0.78, "clean": 0.79, "move_to_first": 0.79, "move_to_last": 0.90},
}
"""Table 1 of the paper: Q-values with the manipulator over the first cell."""
PAPER_BEST = {"P,T": "assemble", "PT,T": "clean", "T,P": "move_to_last"}

TABLE1_EPISODES = 500_000
"""Training episodes of the Table 1 reproduction (the paper reports < 20 000 Q-updates to converge)."""


def inferred_gamma() -> float:
    """gamma from Table 1: Q([PT,T], clean) = 1 + gamma * Q([P,T], assemble)."""
    return (PAPER_TABLE1["PT,T"]["clean"] - 1.0) / PAPER_TABLE1["P,T"]["assemble"]


@dataclass(frozen=True)
class Table1Result:
    """Learned and exact Q-values of Table 1's states beside the paper's."""

    gamma: float
    shaping: ShapingName
    episodes: int
    updates: int
    """Q-updates (the paper's iterations) of the whole run."""
    iterations: int
    """Q-updates until the greedy policy became optimal in every state for good (-1: never)."""
    episodes_to_converge: int
    """Episodes started by then (-1: never)."""
    last_change: int
    """Q-update of the last change of any greedy action (ties between optimal actions too)."""
    greedy_optimal: bool
    """The final greedy policy takes an optimal action in every non-terminal state."""
    states: dict[str, dict[str, dict[str, float]]]
    """state -> action -> {"learned", "exact", "paper"}."""

    def to_dict(self) -> dict[str, object]:
        """The ``paper table1 --json`` output."""
        return {
            "gamma": self.gamma,
            "shaping": self.shaping.value,
            "episodes": self.episodes,
            "updates": self.updates,
            "iterations": self.iterations,
            "episodes_to_converge": self.episodes_to_converge,
            "last_change": self.last_change,
            "greedy_optimal": self.greedy_optimal,
            "states": self.states,
        }


def reproduce_table1(
    episodes: int = TABLE1_EPISODES, seed: int = 0, shaping: ShapingName | str = ShapingName.TABLE1, decay_every: int = 10_000
) -> Table1Result:
    """Train per section 6 and compare with the exact Q* and the paper."""
    shaping = choose(ShapingName, shaping, "shaping")
    gamma = round(inferred_gamma(), 6)
    config = config_for(Reward.PAPER, episodes=episodes, gamma=gamma, epsilon_decay_every=decay_every, seed=seed)
    mdp = paper_mdp(GRID.n_cells, shaping, GRID.rows, GRID.cols)
    exact = value_iteration(mdp, gamma=gamma, tolerance=1e-13)
    live = ~mdp.terminal
    # A state's greedy action is "optimal" when it is one of the exactly optimal ones; changes
    # among tied optimal actions are not changes of the policy's value.
    optimal_set = np.isclose(exact.q, exact.q.max(axis=1, keepdims=True), rtol=0, atol=1e-9)
    state = TrainState.fresh(mdp, config)
    greedy = np.argmax(state.q, axis=1)
    wrong = live & ~optimal_set[np.arange(mdp.n_states), greedy]
    track = {"wrong": int(wrong.sum()), "since": 0 if not wrong.any() else -1, "episodes": 0, "last": 0}

    def watch(st: TrainState, s: int, a: int) -> None:
        best = int(np.argmax(st.q[s]))
        if best == greedy[s]:
            return
        greedy[s] = best
        track["last"] = st.updates
        now_wrong = bool(live[s] and not optimal_set[s, best])
        track["wrong"] += int(now_wrong) - int(wrong[s])
        wrong[s] = now_wrong
        if track["wrong"] == 0 and track["since"] < 0:
            track["since"], track["episodes"] = st.updates, st.started
        elif track["wrong"] > 0:
            track["since"] = -1

    run_reference(mdp, config, state, on_update=watch)
    optimal = track["wrong"] == 0
    states = {}
    for name in PAPER_TABLE1:
        s = mdp.state(GRID.location_of(0), TableState.parse(name, GRID.rows, GRID.cols))
        states[name] = {
            action: {
                "learned": float(state.q[s, ACTION_INDEX[action]]),
                "exact": float(exact.q[s, ACTION_INDEX[action]]),
                "paper": PAPER_TABLE1[name][action],
            }
            for action in ACTIONS
        }
    return Table1Result(
        gamma, shaping, episodes, state.updates, max(track["since"], 0) if optimal else -1,
        track["episodes"] if optimal else -1, track["last"], optimal, states,
    )
