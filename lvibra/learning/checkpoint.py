"""Training checkpoints: the whole TrainState and the run's identity in one npz, written
atomically; a checkpoint resumes only the run it came from."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lvibra.errors import PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz
from lvibra.learning.config import QConfig
from lvibra.learning.curve import LearningCurve
from lvibra.learning.identity import RunIdentity
from lvibra.learning.policy import read_npz
from lvibra.learning.state import EpisodeBatch, TrainState


def checkpoint_path(output: Path | str) -> Path:
    """Where the checkpoint of a run writing ``output`` lives: ``<output>.checkpoint.npz``."""
    output = Path(output)
    return output.with_name(output.name + ".checkpoint.npz")


def state_arrays(state: TrainState) -> dict[str, np.ndarray]:
    """The training state as named arrays."""
    return {
        "q": state.q, "visits": state.visits,
        "rng": np.array(json.dumps(state.rng.bit_generator.state)),
        "counters": np.array([state.started, state.updates], dtype=np.int64),
        **state.batch.arrays(), **state.curve.arrays(),
    }


def state_from_arrays(a: dict[str, np.ndarray]) -> TrainState:
    """Inverse of :func:`state_arrays`."""
    rng = np.random.default_rng()
    rng.bit_generator.state = json.loads(str(a["rng"]))
    return TrainState(a["q"].copy(), a["visits"].copy(), rng, int(a["counters"][0]), int(a["counters"][1]),
                      EpisodeBatch.from_arrays(a), LearningCurve.from_arrays(a))


def _identity_json(identity: RunIdentity, config: QConfig) -> str:
    return json.dumps({**identity.to_dict(), "config": json.loads(config.to_json())}, sort_keys=True)


def save_checkpoint(path: Path | str, identity: RunIdentity, config: QConfig, state: TrainState) -> None:
    """Write the training state of a run atomically."""
    arrays = state_arrays(state)
    arrays["identity"] = np.array(_identity_json(identity, config))
    atomic_write_bytes(path, deterministic_npz(arrays))


def load_checkpoint(path: Path | str, identity: RunIdentity, config: QConfig) -> TrainState:
    """Read a checkpoint; it must come from a run with the same cell, grid, reward and options
    (PolicyFileError otherwise)."""
    arrays = read_npz(path, "checkpoint")
    try:
        saved = json.loads(str(arrays["identity"]))
    except (KeyError, ValueError) as exc:
        raise PolicyFileError(f"checkpoint {path} is not an lvibra training checkpoint ({exc})") from None
    for key, theirs, mine in identity.differences(saved):
        raise PolicyFileError(
            f"checkpoint {path} is for {key} = {theirs!r}, this run has {mine!r}; resume with the options "
            "of the interrupted run, or train afresh without resuming"
        )
    wanted = json.loads(config.to_json())
    for key, value in wanted.items():
        if key != "checkpoint_every" and saved["config"].get(key) != value:
            raise PolicyFileError(
                f"checkpoint {path} was written with {key} = {saved['config'].get(key)!r}, this run "
                f"has {value!r}; resume with the options of the interrupted run"
            )
    return state_from_arrays(arrays)
