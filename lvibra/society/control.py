"""L-VIBRA's control agent: a policy decides who acts next, the authority follows.

Before each action it raises the agent that does it above the other one on the manipulator
and sends it the GOAL (the cell). Trash that blocks nothing is left alone when the policy
says so.
"""

from __future__ import annotations

from lvibra.cell.layout import ActionKind, AnyPolicy, Controller
from lvibra.errors import LvibraError, ParameterError
from lvibra.society.agent import AutonomousAgent
from lvibra.society.authority import MANIPULATOR
from lvibra.society.cell import CellState
from lvibra.society.messages import Kind
from lvibra.society.workers import WORKERS

_DOER = {action: name for name, action in WORKERS.items()}


def as_controller(policy: AnyPolicy) -> Controller:
    """A policy as a (location, table) -> action callable: the policy itself when callable,
    else its ``act`` method; ParameterError for anything else."""
    act = policy if callable(policy) else getattr(policy, "act", None)
    if not callable(act):
        raise ParameterError(
            "policy", f"must be callable or have an act(location, table) method; got {type(policy).__name__}"
        )
    return act


class ControlAgent(AutonomousAgent):
    """Asks its policy what to do next and gives that worker authority and its goal.

    The policy maps the state (arm location index, table) to an action index of the cell's
    :class:`~lvibra.cell.layout.Layout`: a callable (``lvibra.learning`` controllers), or any
    object with an ``act(location, table)`` method."""

    def __init__(self, cell: CellState, policy: AnyPolicy) -> None:
        super().__init__("control")
        self.cell = cell
        self.policy = as_controller(policy)

    def choice(self, location: int | None = None) -> tuple[str, int]:
        """The next work action the policy picks with the arm at ``location`` (by default
        where the cell state has it), following its moves on paper (the worker moves itself):
        the worker that does it and the cell."""
        layout = self.cell.layout
        table = self.cell.table
        location = self.cell.location if location is None else location
        # A policy that only ever moves would loop forever; any sensible one acts well within
        # an episode's step limit.
        for _ in range(layout.step_limit):
            action = self.policy(location, table)
            kind = layout.action_kind(action)
            if kind is ActionKind.MOVE:
                location = layout.apply(location, table, action).location
                continue
            here = layout.cell_at(location)
            if here < 0:
                raise LvibraError(f"control: the policy chose a work action away from the cells (location {location})")
            return _DOER[kind], here
        raise LvibraError("control: the policy keeps moving without acting")

    def decide(self, location: int | None = None) -> str:
        """Act on :meth:`choice`: give its worker authority over the other and its GOAL.
        Returns the worker's name."""
        worker, here = self.choice(location)
        other = next(name for name in WORKERS if name != worker)
        assert self.authority is not None
        self.authority.set(MANIPULATOR, worker, 2)
        self.authority.set(MANIPULATOR, other, 1)
        self.communicator.send(Kind.GOAL, worker, cell=here)
        return worker
