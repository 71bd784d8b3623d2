"""Training a policy for a cell, top to bottom: MDP, Q-learning, checkpoints, policy file.

A run checkpoints atomically to ``<policy>.checkpoint.npz`` at clean boundaries; an interrupted
run (Ctrl-C, SIGTERM) writes its checkpoint before it stops, and ``resume=True`` continues from
it to the same policy an uninterrupted run with the same seed gives. A finished run writes the
policy file and removes the checkpoint.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvibra._version import __version__
from lvibra.cell.spec import CellSpec
from lvibra.errors import ParameterError, StopRequested, TrainingInterrupted
from lvibra.io import check_writable
from lvibra.learning.checkpoint import checkpoint_path, load_checkpoint, save_checkpoint
from lvibra.learning.config import QConfig, config_for
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import CellMDP, paper_mdp, time_mdp
from lvibra.learning.modes import Reward, ShapingName
from lvibra.learning.policy import Policy, PolicyMeta, save_policy
from lvibra.learning.progress import TrainingProgress
from lvibra.learning.qlearning import greedy_policy, train
from lvibra.learning.state import TrainState
from lvibra.motion.model import MotionModel


@dataclass(frozen=True, eq=False)
class TrainTarget:
    """What is trained: a cell's MDP and the identity its policy file records."""

    mdp: CellMDP
    identity: RunIdentity

    def config(self, **overrides: object) -> QConfig:
        """The recommended options for this target's reward and size, with ``overrides``
        (None values ignored): :func:`lvibra.learning.config.config_for` with its states."""
        return config_for(self.identity.reward, states=self.mdp.n_states, **overrides)


def target_for(
    spec: CellSpec, model: MotionModel, reward: Reward | str, shaping: ShapingName | str = ShapingName.TABLE1
) -> TrainTarget:
    """The MDP of a cell for the ``time`` or ``paper`` reward (the paper's with ``shaping``)."""
    identity = RunIdentity.of(spec, reward, shaping)
    if identity.reward is Reward.TIME:
        mdp = time_mdp(model)
    else:
        mdp = paper_mdp(spec.n_cells, identity.shaping, spec.grid.rows, spec.grid.cols)
    return TrainTarget(mdp, identity)


def train_policy(
    target: TrainTarget,
    config: QConfig,
    output: Path | str,
    resume: bool = False,
    progress: Callable[[TrainingProgress], None] | None = None,
) -> tuple[Policy, TrainState]:
    """Train, checkpointing next to ``output``; write the policy file to ``output``.

    ``progress`` is called with a :class:`TrainingProgress` snapshot as the run starts (after a
    checkpoint to resume was read), now and then while it runs, and once at the end.
    """
    output = check_writable(output)
    ckpt = checkpoint_path(output)
    state = None
    if resume:
        if not ckpt.is_file():
            raise ParameterError("resume", f"finds no checkpoint at {ckpt}; train afresh without it")
        state = load_checkpoint(ckpt, target.identity, config)

    def report(st: TrainState) -> None:
        if progress is not None:
            progress(TrainingProgress.of(st, config, target.identity.reward))

    if state is None:
        state = TrainState.fresh(target.mdp, config)
    report(state)  # the run starts: its first snapshot

    stop = {"now": False}

    def on_signal(signum: int, _frame: object) -> None:
        stop["now"] = True

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        state = train(
            target.mdp, config, state, report if progress is not None else None, should_stop=lambda: stop["now"],
            checkpoint=lambda st: save_checkpoint(ckpt, target.identity, config, st),
        )
    except StopRequested as stopped:
        started = stopped.state.started if stopped.state is not None else 0
        raise TrainingInterrupted(ckpt, started, config.episodes) from None
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    meta = PolicyMeta(
        target.identity, gamma=config.gamma, alpha=config.alpha, seed=config.seed, episodes=config.episodes,
        envs=config.envs, lvibra_version=__version__, n_states=target.mdp.n_states, n_actions=target.mdp.n_actions,
    )
    policy = Policy(meta, greedy_policy(state.q), state.q.astype(np.float32))
    save_policy(output, policy)
    ckpt.unlink(missing_ok=True)
    report(state)
    return policy, state
