"""Training checkpoints: the whole TrainState and the run's identity in one npz, written
atomically; a checkpoint resumes only the run it came from, and only once its content is
checked against the run's MDP and options (a damaged one is refused, never trained on).

A checkpoint is private to the run writing it: a run holds :func:`output_lock` (an
``fcntl.flock`` on ``<output>.lock``) from before it reads a checkpoint until it has written
its policy, so a second run on the same output stops before it touches either file. The OS
drops the lock when its process dies, so a killed run never blocks the next one.
"""

from __future__ import annotations

import fcntl
import json
import os
import stat
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.errors import OutputError, OutputInUseError, ParameterError, PolicyFileError
from lvibra.io import atomic_write_bytes, deterministic_npz, temporary
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import CellMDP
from lvibra.learning.policy_file import read_npz
from lvibra.learning.tabular.config import QConfig
from lvibra.learning.tabular.curve import LearningCurve, curve_stride
from lvibra.learning.tabular.state import EpisodeBatch, TrainState, q_table_problem

ARRAYS = {
    "q": np.float64, "visits": np.int32, "rng": np.str_, "counters": np.int64, "identity": np.str_,
    "env_state": np.int64, "env_steps": np.int64, "env_return": np.float64, "env_episode": np.int64,
    "env_start": np.int64,
    "curve_episode": np.int64, "curve_return": np.float64, "curve_done": np.bool_, "curve_start": np.int64,
}
"""Every array of a checkpoint and the type it holds (integers of another width are accepted)."""


def checkpoint_path(output: Path | str) -> Path:
    """Where the checkpoint of a run writing ``output`` lives: ``<output>.checkpoint.npz``."""
    output = Path(output)
    return output.with_name(output.name + ".checkpoint.npz")


def require_checkpoint(path: Path) -> Path:
    """``path``, once a checkpoint to resume is there; ParameterError naming ``resume`` when
    none is (every trainer's resume starts here)."""
    if not path.is_file():
        raise ParameterError("resume", f"finds no checkpoint at {path}; train afresh without it")
    return path


def lock_path(output: Path | str) -> Path:
    """The lock a run writing ``output`` holds: ``<output>.lock``."""
    output = Path(output)
    return output.with_name(output.name + ".lock")


_HELD: dict[Path, int] = {}
"""The locks this process holds -> the thread holding each."""


@contextmanager
def output_lock(output: Path | str) -> Iterator[Path]:
    """Hold the lock of the run writing ``output`` (and its checkpoint) for the ``with`` block.

    OutputInUseError at once when another run holds it. The lock file is removed on the way
    out while still locked; a run that opened it just before then finds it removed and locks
    the new one, so two runs never both hold a lock. Like a re-entrant lock, a block inside a
    block of the same output in the same thread holds nothing more (a front end may take the
    lock before it builds what the run needs); another thread is another run.
    """
    path = lock_path(output)
    if _HELD.get(path.resolve()) == threading.get_ident():
        yield path
        return
    while True:
        try:  # never through a link: the lock is a file of its own
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot create the lock {path} of this run: {exc.strerror}; move what is there "
                              "away") from None
        opened = os.fstat(fd)
        if not stat.S_ISREG(opened.st_mode) or opened.st_size:
            os.close(fd)  # a lock is an empty file: this one is someone's data
            raise OutputError(f"{path} is not an lvibra lock (it is not an empty file); move it away, it is "
                              "where this run keeps its lock")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputInUseError(output, path) from None
        except OSError as exc:
            os.close(fd)
            raise OutputError(f"cannot lock {path} (the file system refuses locks: {exc.strerror})") from None
        try:
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # the run that held it removed it as we opened it: lock the new one
    held = path.resolve()
    _HELD[held] = threading.get_ident()
    try:
        with temporary(path):  # a stop at any moment removes it too
            yield path
    finally:
        del _HELD[held]
        path.unlink(missing_ok=True)
        os.close(fd)


def state_arrays(state: TrainState) -> dict[str, np.ndarray]:
    """The training state as named arrays."""
    return {
        "q": state.q, "visits": state.visits,
        "rng": np.array(json.dumps(state.rng.bit_generator.state)),
        "counters": np.array([state.started, state.updates], dtype=np.int64),
        **state.batch.arrays(), **state.curve.arrays(),
    }


def _generator(text: str) -> np.random.Generator:
    rng = np.random.default_rng()
    rng.bit_generator.state = json.loads(text)
    return rng


def state_from_arrays(a: dict[str, np.ndarray]) -> TrainState:
    """Inverse of :func:`state_arrays` (for arrays :func:`load_checkpoint` has checked: integers
    of another width are cast to the trainer's own)."""
    started, updates = (int(v) for v in a["counters"])
    a = {k: v.astype(ARRAYS[k]) if k in ARRAYS and ARRAYS[k] is not np.str_ else v for k, v in a.items()}
    return TrainState(a["q"], a["visits"], _generator(str(a["rng"])), started, updates,
                      EpisodeBatch.from_arrays(a), LearningCurve.from_arrays(a))


def _identity_json(identity: RunIdentity, config: QConfig) -> str:
    return json.dumps({**identity.to_dict(), "config": json.loads(config.to_json())}, sort_keys=True)


def save_checkpoint(path: Path | str, identity: RunIdentity, config: QConfig, state: TrainState) -> None:
    """Write the training state of a run atomically."""
    arrays = state_arrays(state)
    arrays["identity"] = np.array(_identity_json(identity, config))
    atomic_write_bytes(path, deterministic_npz(arrays))


class _Damage(Exception):
    """Internal: what is wrong with a checkpoint's content (the loader names the file)."""


def _holds(dtype: np.dtype, kind: type) -> bool:
    if kind is np.str_:
        return dtype.kind == "U"
    if np.issubdtype(kind, np.integer):
        return dtype.kind in "iu"
    return dtype == np.dtype(kind)


def _check_types(a: dict[str, np.ndarray]) -> None:
    missing = [name for name in ARRAYS if name not in a]
    if missing:
        raise _Damage(f"it has no {', '.join(missing)} array{'s' if len(missing) > 1 else ''}")
    for name, kind in ARRAYS.items():
        if not _holds(a[name].dtype, kind):
            want = "integers" if np.issubdtype(kind, np.integer) else "text" if kind is np.str_ else np.dtype(kind).name
            raise _Damage(f"{name} holds {a[name].dtype.name}, not {want}")
    for name in ("rng", "identity"):
        if a[name].shape != ():
            raise _Damage(f"{name} is an array of shape {a[name].shape}, not one text")


def _check_rng(a: dict[str, np.ndarray]) -> None:
    try:
        _generator(str(a["rng"]))
    except (TypeError, ValueError, KeyError, OverflowError) as exc:
        raise _Damage(f"rng is not the state of a PCG64 generator, numpy's default ({exc})") from None


def _check_tables(a: dict[str, np.ndarray], mdp: CellMDP) -> None:
    """Q (S, A) finite on the valid actions and -inf on the others; visits >= 0 of that shape."""
    shape = (mdp.n_states, mdp.n_actions)
    for name in ("q", "visits"):
        if a[name].shape != shape:
            raise _Damage(f"{name} has shape {a[name].shape}, the run's MDP {shape} (states x actions)")
    problem = q_table_problem(a["q"], mdp.valid)
    if problem:
        raise _Damage(problem)
    visits = a["visits"]
    if visits.size and (visits.min() < 0 or visits.max() > np.iinfo(np.int32).max):
        raise _Damage(f"visits hold {visits.min()}..{visits.max()}, not counts in [0, 2^31)")


def _check_counters(a: dict[str, np.ndarray], config: QConfig) -> tuple[int, int]:
    """(started, updates), each in its range."""
    counters = a["counters"]
    if counters.shape != (2,):
        raise _Damage(f"counters has shape {counters.shape}, not (2,) (episodes started, Q-updates)")
    started, updates = int(counters[0]), int(counters[1])
    if not 0 <= started <= config.episodes:
        raise _Damage(f"it has started {started} episodes, not in [0, {config.episodes}] (the run's episodes)")
    visited = int(a["visits"].sum(dtype=np.int64))
    if updates < 0:
        raise _Damage(f"it counts {updates} Q-updates, not >= 0")
    if updates < visited:
        raise _Damage(f"it counts {updates} Q-updates, fewer than the {visited} visits of its table")
    return started, updates


def _in_range(name: str, values: np.ndarray, low: int, high: int) -> None:
    if values.size and (values.min() < low or values.max() >= high):
        raise _Damage(f"{name} holds {values.min()}..{values.max()}, outside [{low}, {high})")


def _check_batch(a: dict[str, np.ndarray], mdp: CellMDP, config: QConfig, started: int) -> int:
    """The episodes in flight: one entry per parallel slot. Returns how many are running."""
    names = ("env_state", "env_steps", "env_return", "env_episode", "env_start")
    shapes = {a[n].shape for n in names}
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        raise _Damage(f"the arrays of the episodes in flight ({', '.join(names)}) are not 1-d of one length")
    n = len(a["env_state"])
    slots = 0 if config.envs == 1 or started == 0 else min(config.envs, config.episodes)
    if n != slots:
        raise _Damage(f"it holds {n} episodes in flight, a run of {config.envs} parallel episodes has {slots}")
    _in_range("env_state", a["env_state"], 0, mdp.n_states)
    _in_range("env_start", a["env_start"], 0, mdp.n_states)
    _in_range("env_steps", a["env_steps"], 0, config.step_limit(mdp.layout) + 1)
    _in_range("env_episode", a["env_episode"], -1, started)
    if not np.all(np.isfinite(a["env_return"])):
        raise _Damage("env_return holds NaN or infinite returns")
    running = a["env_episode"][a["env_episode"] >= 0]
    if len(np.unique(running)) != len(running):
        raise _Damage("two slots of env_episode run the same episode")
    if started < config.episodes and len(running) < n:
        raise _Damage(f"a slot is idle with {config.episodes - started} episodes still to start")
    return len(running)


def _check_curve(a: dict[str, np.ndarray], mdp: CellMDP, config: QConfig, started: int, finished: int) -> None:
    """Every k-th finished episode: increasing ids of started episodes, finite returns."""
    names = ("curve_episode", "curve_return", "curve_done", "curve_start")
    shapes = {a[n].shape for n in names}
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        raise _Damage(f"the arrays of the learning curve ({', '.join(names)}) are not 1-d of one length")
    episode, stride = a["curve_episode"], curve_stride(config)
    if len(episode) > finished:
        raise _Damage(f"the learning curve records {len(episode)} episodes of the {finished} finished")
    _in_range("curve_episode", episode, 0, started)
    if np.any(np.diff(episode) <= 0) or np.any(episode % stride):
        raise _Damage(f"curve_episode is not increasing multiples of {stride}")
    _in_range("curve_start", a["curve_start"], 0, mdp.n_states)
    if not np.all(np.isfinite(a["curve_return"])):
        raise _Damage("curve_return holds NaN or infinite returns")


def _check_content(a: dict[str, np.ndarray], mdp: CellMDP, config: QConfig) -> TrainState:
    """The training state of arrays ``a``, once every array is checked (_Damage otherwise)."""
    _check_types(a)
    _check_rng(a)
    _check_tables(a, mdp)
    started, _ = _check_counters(a, config)
    running = _check_batch(a, mdp, config, started)
    _check_curve(a, mdp, config, started, started - running)
    return state_from_arrays(a)


def _saved_identity(path: Path | str, arrays: dict[str, Any]) -> dict[str, Any]:
    """The identity and options a checkpoint records."""
    def foreign(why: str) -> PolicyFileError:
        return PolicyFileError(f"checkpoint {path} is not an lvibra training checkpoint ({why}); delete it and "
                               "train afresh without resuming")

    if "identity" not in arrays:
        raise foreign("it has no identity array")
    try:
        saved = json.loads(str(arrays["identity"]))
    except ValueError as exc:
        raise foreign(f"its identity is not JSON: {exc}") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict):
        raise foreign("its identity records no run options")
    return saved


def load_checkpoint(path: Path | str, identity: RunIdentity, config: QConfig, mdp: CellMDP) -> TrainState:
    """Read a checkpoint; it must come from a run with the same cell, grid, reward and options,
    and hold a training state of ``mdp`` (PolicyFileError otherwise, naming what is wrong)."""
    arrays = read_npz(path, "checkpoint")
    saved = _saved_identity(path, arrays)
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
    try:
        return _check_content(arrays, mdp, config)
    except _Damage as damage:
        raise PolicyFileError(
            f"checkpoint {path} is damaged: {damage}; delete it and train afresh without resuming"
        ) from None
