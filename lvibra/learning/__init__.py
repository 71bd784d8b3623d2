"""L-VIBRA learning: the cell MDP, Q-learning, the exact optimum, baselines and plans.

What a user needs is here; everything else stays importable from the module that defines it
(``lvibra.learning.tabular.batched.run_batched``, ``lvibra.learning.shaping.SHAPINGS``, ...).
"""

from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import CellMDP, paper_mdp, time_mdp
from lvibra.learning.modes import QInit, Reward, ShapingName, Solver
from lvibra.learning.paper import reproduce_table1
from lvibra.learning.policy import Policy, load_policy
from lvibra.learning.solve import plan_table
from lvibra.learning.solvers.baselines import fixed_controller, greedy_controller
from lvibra.learning.solvers.exact import solve_table, value_iteration
from lvibra.learning.tabular.config import QConfig, config_for
from lvibra.learning.tabular.figure import plot_curve
from lvibra.learning.tabular.progress import TrainingProgress
from lvibra.learning.tabular.qlearning import rollout, train
from lvibra.learning.tabular.state import TrainState
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.task.play import Plan

__all__ = [
    "CellMDP",
    "Plan",
    "Policy",
    "QConfig",
    "QInit",
    "Reward",
    "RunIdentity",
    "ShapingName",
    "Solver",
    "TrainState",
    "TrainingProgress",
    "config_for",
    "fixed_controller",
    "greedy_controller",
    "load_policy",
    "paper_mdp",
    "plan_table",
    "plot_curve",
    "reproduce_table1",
    "rollout",
    "solve_table",
    "target_for",
    "time_mdp",
    "train",
    "train_policy",
    "value_iteration",
]
