"""One entry point for planning a start table with any solver: :func:`plan_table` on a one-arm
cell's motion model, :func:`plan_cell` on any cell (one arm or several) with each arm's trajectory."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from lvibra.cell.layout import AnyPolicy, Controller
from lvibra.cell.shared import SharedCellSpec
from lvibra.cell.spec import CellSpec
from lvibra.cell.table import TableState
from lvibra.errors import ParameterError, PolicyFileError
from lvibra.learning.identity import RunIdentity
from lvibra.learning.modes import HUMAN_AWARE, Reward, Solver, choose
from lvibra.learning.plan import execute, run_controller
from lvibra.learning.policy import policy_of, read_policy
from lvibra.learning.policy_file import NEURAL_FORMAT, PEOPLE_FORMAT, policy_format, read_npz
from lvibra.learning.solvers.baselines import CONTROLLERS, greedy_controller
from lvibra.learning.solvers.closed_form import closed_form_plan
from lvibra.learning.solvers.exact import solve_table
from lvibra.learning.team_learner import LearnerKind
from lvibra.motion.model import MotionModel
from lvibra.task.play import Plan

if TYPE_CHECKING:
    from lvibra.motion.trajectory import Trajectory
    from lvibra.task.game import Team


def policy_controller(spec: CellSpec, model: MotionModel, path: Path | str) -> Controller:
    """The time-reward policy file at ``path``, tabular or neural (the file says which),
    checked against cell ``spec`` and its motion model (PolicyFileError when it was learned for
    another cell, grid or reward, or a neural one for another workplace). Both are controllers:
    ``controller(location, table)`` and ``controller.act(location, table)`` give the action."""
    arrays = read_npz(path, "policy file")  # read once, whichever kind it is
    found = policy_format(arrays)
    if found == PEOPLE_FORMAT:
        from lvibra.learning.people_policy import people_policy_of

        return people_policy_of(arrays, path, spec, model)  # type: ignore[return-value]
    if found == NEURAL_FORMAT:  # JAX is imported only for a neural policy
        from lvibra.learning.neural.neural_policy import neural_policy_of

        neural = neural_policy_of(arrays, path)
        neural.check_cell(spec)
        return neural.controller(model)  # type: ignore[return-value]
    policy = policy_of(arrays, path, arms=1)
    policy.check(RunIdentity.of(spec, Reward.TIME))
    if policy.meta.n_states != model.layout.n_states:
        raise PolicyFileError(
            f"policy file {str(path)!r} has {policy.meta.n_states} states, the cell's MDP {model.layout.n_states}"
        )
    return policy.learner  # type: ignore[no-any-return]


def controller_for(spec: CellSpec, model: MotionModel, policy: Path | str) -> AnyPolicy:
    """The control agent's policy: the greedy baseline for ``"greedy"`` (Solver.GREEDY), the
    policy that sees the people for ``"human-aware"`` (:class:`~lvibra.learning.solvers.aware.HumanAware`),
    else the policy file at ``policy`` (checked as :func:`policy_controller` does)."""
    if str(policy) == Solver.GREEDY:
        return greedy_controller(model)
    if str(policy) == HUMAN_AWARE:
        from lvibra.learning.solvers.aware import HumanAware

        return HumanAware(model)
    return policy_controller(spec, model, policy)


def plan_table(
    spec: CellSpec, model: MotionModel, table: TableState, solver: Solver | str, policy: Path | str | None = None
) -> Plan:
    """The plan of ``solver`` for ``table``, the arm starting at home (``policy``: the policy
    file of the ``policy`` solver)."""
    solver = _solver_and_policy(solver, policy)
    if not isinstance(table, TableState):
        raise ParameterError("table", f"must be a TableState (TableState.parse(\"P,T;*,*\")), not {type(table).__name__}")
    if solver is Solver.ONE_ARM:
        raise ParameterError("solver", "one-arm compares with several arms; it plans cells of several arms (--cell panda2, panda3) only")
    if table.done:
        return Plan(table, (), True, 0.0, solver)
    if solver is Solver.EXACT:
        return execute(model, table, solve_table(model, table).actions, solver)
    if solver is Solver.CLOSED_FORM:
        return execute(model, table, closed_form_plan(model, table).actions, solver)
    if solver is Solver.POLICY:
        assert policy is not None
        return run_controller(model, table, policy_controller(spec, model, policy), solver)
    return run_controller(model, table, CONTROLLERS[solver](model), solver)


def _solver_and_policy(solver: Solver | str, policy: Path | str | None) -> Solver:
    """The solver; ParameterError unless a policy file is given exactly for the policy solver."""
    solver = choose(Solver, solver, "solver")
    if solver is Solver.POLICY and policy is None:
        raise ParameterError("policy", "is needed by the policy solver: a policy file lvibra train wrote for this cell")
    if policy is not None and solver is not Solver.POLICY:
        raise ParameterError("policy", f"is only used by the policy solver, not by {solver.value}")
    return solver


class Planned(NamedTuple):
    """A plan and what it ran on."""

    plan: Plan
    team: Team
    """The cell's arms as a game (one arm: a team of one): their names, motion models and period."""
    paths: tuple[Trajectory, ...]
    """Each arm's executed joint trajectory, on one time base."""


def plan_cell(spec: CellSpec | SharedCellSpec, table: TableState, solver: Solver | str,
              policy: Path | str | None = None, cache: bool = True, time_limit_s: float | None = None,
              search: int | None = None) -> Planned:
    """The plan of ``solver`` for ``table`` on any cell, every arm starting at home, and each
    arm's trajectory: one arm planned over its MDP (:func:`plan_table`), several in their game
    (:func:`~lvibra.learning.solvers.team_plan.plan_team`, or the policy file's learner, checked
    against the cell before the game is built). ``time_limit_s`` [s] bounds the exact search of
    several arms (:func:`~lvibra.learning.solvers.team_anytime.anytime`: the best plan found
    and a proven lower bound), whose plays are the policy file's with ``solver`` policy.
    ``search`` rollouts of a neural policy of several arms are played at once and the best
    plan kept (:func:`~lvibra.learning.neural.team_search.rollout_search`; with a time limit,
    the search starts from it)."""
    from lvibra.task.build import build_team
    from lvibra.task.play import run, trajectories

    solver = _solver_and_policy(solver, policy)  # before any build
    if time_limit_s is not None:
        _check_time_limit(spec, solver, time_limit_s)
    if search is not None:
        _check_search(spec, solver, search)
    if not isinstance(spec, SharedCellSpec):
        team = build_team(spec, cache=cache)
        plan = plan_table(spec, team.models[0], table, solver, policy)
        return Planned(plan, team, (plan.trajectory(team.models[0]),))
    from lvibra.learning.solvers.team_plan import plan_team

    learned = None if policy is None else read_policy(policy, len(spec.arm_names))
    if learned is not None:
        learned.check(RunIdentity.of_game(spec))  # before the game is built: a wrong grid costs no build
        if search is not None and learned.meta.learner != LearnerKind.NEURAL:
            raise ParameterError("search", f"plays rollouts of a neural policy (lvibra train --learner neural); "
                                 f"{policy} holds a {learned.meta.learner} Q-table: leave --search out")
    team = build_team(spec, cache=cache)
    if learned is not None:
        learned.check(RunIdentity.of_game(spec, team))
    if time_limit_s is not None:
        from lvibra.learning.solvers.team_anytime import anytime

        if learned is None:
            plan = anytime(team, table, time_limit_s)
        else:
            first = None
            if search is not None:
                from lvibra.learning.neural.team_search import best_rollout

                first = best_rollout(learned.learner, team, table, search)
            plan = anytime(team, table, time_limit_s, chooser=learned.learner, solver=solver.value, incumbent=first)
    elif search is not None:
        from lvibra.learning.neural.team_search import rollout_search

        assert learned is not None
        plan = rollout_search(learned.learner, team, table, search, solver=solver.value)
    elif learned is not None:
        plan = run(team, table, learned.learner, solver.value)
    else:
        plan = plan_team(team, table, solver.value)
    return Planned(plan, team, trajectories(team, plan))


def _check_search(spec: CellSpec | SharedCellSpec, solver: Solver, search: int) -> None:
    """Rollouts are played of a policy of several arms; nothing else takes them."""
    from lvibra.learning.neural.team_search import check_rollouts

    if solver is not Solver.POLICY:
        raise ParameterError("search", f"plays rollouts of a learned policy; the {solver.value} solver takes none: give "
                             "--solver policy --policy P, or leave --search out")
    if not isinstance(spec, SharedCellSpec):
        raise ParameterError("search", "plays rollouts of a policy of several arms (--cell panda2, panda3); on a cell "
                             "of one arm leave it out")
    check_rollouts(search)


def _check_time_limit(spec: CellSpec | SharedCellSpec, solver: Solver, time_limit_s: float) -> None:
    """A time limit bounds the exact search of several arms; nothing else takes one."""
    from lvibra.learning.solvers.team_anytime import check_time_limit

    if not isinstance(spec, SharedCellSpec):
        raise ParameterError("time_limit_s", "bounds the exact search of several arms; on a cell of one arm the exact "
                             "plan is solved outright (value iteration): leave it out")
    if solver not in (Solver.EXACT, Solver.POLICY):
        raise ParameterError("time_limit_s", f"bounds the exact search; the {solver.value} solver takes none: give "
                             "--solver exact (or policy, to search from a policy's plays) or leave it out")
    check_time_limit(time_limit_s)
