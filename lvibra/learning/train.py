"""Training a policy for a cell, top to bottom: MDP, Q-learning, checkpoints, policy file.

A run checkpoints atomically to ``<policy>.checkpoint.npz`` at clean boundaries; an interrupted
run (Ctrl-C, SIGTERM) writes its checkpoint before it stops, and ``resume=True`` continues from
it to the same policy an uninterrupted run with the same seed gives. A finished run writes the
policy file and removes the checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvibra._version import __version__
from lvibra.errors import LvibraError, StopRequested, TrainingInterrupted
from lvibra.learning.mdp import CellMDP, paper_mdp, time_mdp
from lvibra.learning.policy import Policy, PolicyMeta, read_npz, save_policy
from lvibra.learning.qlearning import QConfig, TrainState, config_json, greedy_policy, train
from lvibra.io import atomic_write_bytes, deterministic_npz

TIME_DEFAULTS = dict(alpha=1.0, gamma=1.0, q_init="bound", curriculum=0.5)
"""Q-learning options for the time reward (see README, "Learning"): the exact update of a
deterministic MDP, no discount (the return is minus the task time), values started at an
optimistic lower bound of the remaining time, and a curriculum over the number of pieces."""
PAPER_DEFAULTS = dict(
    alpha=0.0, gamma=0.9, q_init="zero", random_location=True, epsilon=0.2, epsilon_decay=0.99,
    epsilon_decay_every=10_000,
)
"""Q-learning options for the paper reward: section 4's alpha = 1/(1 + visits), gamma 0.9 (see
lvibra.learning.paper), exploration 20% decayed by 0.99 every 10 000 episodes."""


@dataclass(frozen=True)
class TrainTarget:
    """What is trained: a cell's MDP and the identity a policy file records."""

    mdp: CellMDP
    cell: str
    cell_digest: str
    rows: int
    cols: int
    reward: str
    shaping: str


def target_for(spec, model, reward: str, shaping: str = "table1") -> TrainTarget:
    """The MDP of a cell for the ``time`` or ``paper`` reward."""
    if reward == "time":
        mdp = time_mdp(model)
    elif reward == "paper":
        mdp = paper_mdp(spec.n_cells, shaping, spec.grid.rows, spec.grid.cols)
    else:
        raise LvibraError(f"--reward {reward!r} is unknown; use time or paper")
    return TrainTarget(mdp, spec.name, spec.digest(), spec.grid.rows, spec.grid.cols, reward,
                       shaping if reward == "paper" else "")


def checkpoint_path(output: Path) -> Path:
    """Where the checkpoint of a run writing ``output`` lives."""
    return output.with_name(output.name + ".checkpoint.npz")


def _identity(target: TrainTarget, config: QConfig) -> str:
    return json.dumps({
        "cell_digest": target.cell_digest, "rows": target.rows, "cols": target.cols,
        "reward": target.reward, "shaping": target.shaping, "config": json.loads(config_json(config)),
    }, sort_keys=True)


def save_checkpoint(path: Path, target: TrainTarget, config: QConfig, state: TrainState) -> None:
    """Write the training state atomically."""
    arrays = state.arrays()
    arrays["identity"] = np.array(_identity(target, config))
    atomic_write_bytes(path, deterministic_npz(arrays))


def load_checkpoint(path: Path, target: TrainTarget, config: QConfig) -> TrainState:
    """Read a checkpoint; it must come from a run with the same cell, grid, reward and options."""
    arrays = read_npz(path, "checkpoint")
    try:
        saved = json.loads(str(arrays["identity"]))
    except (KeyError, ValueError) as exc:
        raise LvibraError(f"checkpoint {path} is not an lvibra training checkpoint ({exc})") from None
    wanted = json.loads(_identity(target, config))
    for key in ("cell_digest", "rows", "cols", "reward", "shaping"):
        if saved.get(key) != wanted[key]:
            raise LvibraError(
                f"checkpoint {path} is for {key} = {saved.get(key)!r}, this run has {wanted[key]!r}; "
                "resume with the options of the interrupted run, or start afresh without --resume"
            )
    for key, value in wanted["config"].items():
        if key != "checkpoint_every" and saved["config"].get(key) != value:
            raise LvibraError(
                f"checkpoint {path} was written with {key} = {saved['config'].get(key)!r}, this run "
                f"has {value!r}; resume with the options of the interrupted run"
            )
    return TrainState.from_arrays(arrays)


def train_policy(
    target: TrainTarget,
    config: QConfig,
    output: Path,
    resume: bool = False,
    progress: Callable[[TrainState], None] | None = None,
) -> tuple[Policy, TrainState]:
    """Train, checkpointing next to ``output``; write the policy file to ``output``."""
    output = Path(output)
    folder = output.parent if str(output.parent) else Path(".")
    if not folder.is_dir():
        raise LvibraError(f"cannot write {output}: folder {folder} does not exist")
    ckpt = checkpoint_path(output)
    state = None
    if resume:
        if not ckpt.is_file():
            raise LvibraError(f"--resume: no checkpoint at {ckpt}; run without --resume to start")
        state = load_checkpoint(ckpt, target, config)

    stop = {"now": False}

    def on_signal(signum: int, _frame: object) -> None:
        stop["now"] = True

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        state = train(
            target.mdp, config, state, progress, should_stop=lambda: stop["now"],
            checkpoint=lambda st: save_checkpoint(ckpt, target, config, st),
        )
    except StopRequested as stop:
        started = stop.state.started if stop.state is not None else 0
        raise TrainingInterrupted(ckpt, started, config.episodes) from None
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    mdp = target.mdp
    meta = PolicyMeta(
        cell=target.cell, cell_digest=target.cell_digest, rows=target.rows, cols=target.cols,
        reward=target.reward, shaping=target.shaping, gamma=config.gamma, alpha=config.alpha,
        seed=config.seed, episodes=config.episodes, envs=config.envs, lvibra_version=__version__,
        n_states=mdp.n_states, n_actions=mdp.n_actions,
    )
    policy = Policy(meta, greedy_policy(state.q), state.q.astype(np.float32))
    save_policy(output, policy)
    ckpt.unlink(missing_ok=True)
    return policy, state


def config_for(reward: str, **overrides: object) -> QConfig:
    """The recommended options of a reward mode, with ``overrides`` (None values ignored)."""
    base = dict(TIME_DEFAULTS if reward == "time" else PAPER_DEFAULTS)
    base.update({k: v for k, v in overrides.items() if v is not None})
    fields = {f.name for f in dataclasses.fields(QConfig)}
    unknown = set(base) - fields
    if unknown:
        raise LvibraError(f"unknown Q-learning options {sorted(unknown)}; known: {sorted(fields)}")
    return QConfig(**base)  # type: ignore[arg-type]
