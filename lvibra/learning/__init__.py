"""L-VIBRA learning: the cell MDP, Q-learning, the exact optimum, baselines and plans."""

from lvibra.learning.baselines import fixed_controller, greedy_controller
from lvibra.learning.exact import OptimalPlan, Solution, solve_table, value_iteration
from lvibra.learning.mdp import SHAPINGS, CellMDP, PaperShaping, paper_mdp, reachable_configs, step, time_mdp
from lvibra.learning.paper import PAPER_TABLE1, Table1Result, inferred_gamma, reproduce_table1
from lvibra.learning.plan import Plan, PlanStep, execute, run_controller
from lvibra.learning.policy import Policy, PolicyFileError, PolicyMeta, load_policy, save_policy
from lvibra.learning.qlearning import QConfig, TrainState, greedy_policy, rollout, run_batched, run_reference, train
from lvibra.learning.solve import SOLVERS, plan_table
from lvibra.learning.train import PAPER_DEFAULTS, TIME_DEFAULTS, TrainingInterrupted, config_for, target_for, train_policy

__all__ = [
    "PAPER_DEFAULTS",
    "PAPER_TABLE1",
    "SHAPINGS",
    "SOLVERS",
    "TIME_DEFAULTS",
    "CellMDP",
    "OptimalPlan",
    "PaperShaping",
    "Plan",
    "PlanStep",
    "Policy",
    "PolicyFileError",
    "PolicyMeta",
    "QConfig",
    "Solution",
    "Table1Result",
    "TrainState",
    "TrainingInterrupted",
    "config_for",
    "execute",
    "fixed_controller",
    "greedy_controller",
    "greedy_policy",
    "inferred_gamma",
    "load_policy",
    "paper_mdp",
    "plan_table",
    "reachable_configs",
    "reproduce_table1",
    "rollout",
    "run_batched",
    "run_controller",
    "run_reference",
    "save_policy",
    "solve_table",
    "step",
    "target_for",
    "time_mdp",
    "train",
    "train_policy",
    "value_iteration",
]
