"""Scale-out: sweeps of training runs, a policy's evaluation over many tables and safety
campaigns, in pieces on Ray, a local process pool or this process, with the same results."""

from lvibra.scale.campaign import Campaign, run_campaign
from lvibra.scale.evaluate import Evaluation, evaluate_policy
from lvibra.scale.runner import Backend, Runner, WorkerLost
from lvibra.scale.sweep import SweepSpec, run_sweep
from lvibra.scale.sweep_file import load_sweep
from lvibra.scale.tables import evaluation_tables

__all__ = [
    "Backend",
    "Campaign",
    "Evaluation",
    "Runner",
    "SweepSpec",
    "WorkerLost",
    "evaluate_policy",
    "evaluation_tables",
    "load_sweep",
    "run_campaign",
    "run_sweep",
]
