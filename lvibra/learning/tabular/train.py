"""Training a policy for a cell, top to bottom: MDP, Q-learning, checkpoints, policy file.

A run checkpoints atomically to ``<policy>.checkpoint.npz`` at clean boundaries; an interrupted
run (Ctrl-C, SIGTERM) writes its checkpoint before it stops, and ``resume=True`` continues from
it to the same policy an uninterrupted run with the same seed gives. A finished run writes the
policy file and removes the checkpoint. A run holds the lock of its output from before it reads
a checkpoint until it has written its policy: a second run on the same output stops at once
(OutputInUseError), and a checkpoint is resumed only once its content is checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvibra._version import __version__
from lvibra.cell.spec import CellSpec
from lvibra.errors import StopRequested, TrainingInterrupted
from lvibra.io import check_writable
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import CellMDP, paper_mdp, time_mdp
from lvibra.learning.modes import Reward, ShapingName
from lvibra.learning.policy import Policy, PolicyMeta, QTable, save_policy
from lvibra.learning.run_control import stop_signals
from lvibra.learning.tables import check_size
from lvibra.learning.tabular.checkpoint import (
    checkpoint_path,
    load_checkpoint,
    output_lock,
    require_checkpoint,
    save_checkpoint,
)
from lvibra.learning.tabular.config import QConfig, config_for
from lvibra.learning.tabular.progress import TrainingProgress
from lvibra.learning.tabular.qlearning import greedy_policy, train
from lvibra.learning.tabular.state import TrainState
from lvibra.motion.model import MotionModel


@dataclass(frozen=True, eq=False)
class TrainTarget:
    """What is trained: a cell's MDP and the identity its policy file records."""

    mdp: CellMDP
    identity: RunIdentity

    def config(self, **overrides: object) -> QConfig:
        """The recommended options for this target's reward and size, with ``overrides``
        (None values ignored): :func:`lvibra.learning.tabular.config.config_for` with its states."""
        return config_for(self.identity.reward, states=self.mdp.n_states, **overrides)


def check_trainable(spec: CellSpec, reward: Reward | str, shaping: ShapingName | str = ShapingName.TABLE1) -> RunIdentity:
    """The identity of a run on ``spec`` with ``reward``, once its table is known to fit
    (LvibraError otherwise): what a front end checks before it builds the motion model."""
    identity = RunIdentity.of(spec, reward, shaping)
    layout = identity.layout
    check_size(layout, layout.n_configs)
    return identity


def target_for(
    spec: CellSpec, model: MotionModel, reward: Reward | str, shaping: ShapingName | str = ShapingName.TABLE1
) -> TrainTarget:
    """The MDP of a cell for the ``time`` or ``paper`` reward (the paper's with ``shaping``)."""
    identity = check_trainable(spec, reward, shaping)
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
    OutputInUseError, before anything is read or written, when another run is writing
    ``output``; PolicyFileError when the checkpoint to resume is not this run's or is damaged.
    """
    output = check_writable(output)
    with output_lock(output):
        return _train_locked(target, config, output, resume, progress)


def _train_locked(
    target: TrainTarget,
    config: QConfig,
    output: Path,
    resume: bool,
    progress: Callable[[TrainingProgress], None] | None,
) -> tuple[Policy, TrainState]:
    """:func:`train_policy` once the run holds the lock of ``output``."""
    ckpt = checkpoint_path(output)
    meta = PolicyMeta(
        target.identity, gamma=float(config.gamma), alpha=float(config.alpha), seed=int(config.seed),
        episodes=int(config.episodes), envs=int(config.envs), lvibra_version=__version__,
        n_states=target.mdp.n_states, n_actions=target.mdp.n_actions,
    )  # checked before any work
    state = None
    if resume:
        state = load_checkpoint(require_checkpoint(ckpt), target.identity, config, target.mdp)

    def report(st: TrainState) -> None:
        if progress is not None:
            progress(TrainingProgress.of(st, config, target.identity.reward))

    if state is None:
        state = TrainState.fresh(target.mdp, config)
    report(state)  # the run starts: its first snapshot

    with stop_signals() as stop:
        try:
            state = train(
                target.mdp, config, state, report if progress is not None else None, should_stop=lambda: bool(stop),
                checkpoint=lambda st: save_checkpoint(ckpt, target.identity, config, st),
            )
        except StopRequested as stopped:
            started = stopped.state.started if stopped.state is not None else 0
            raise TrainingInterrupted(ckpt, started, config.episodes, stop["signum"]) from None

    policy = Policy(meta, QTable(target.identity.layout, greedy_policy(state.q), state.q.astype(np.float32)))
    save_policy(output, policy)
    ckpt.unlink(missing_ok=True)
    report(state)
    return policy, state
