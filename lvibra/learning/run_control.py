"""What every training run does around its loop: catch the stopping signals (:func:`stop_signals`)
and, for the compiled learners, keep their whole runner state as a checkpoint
(:func:`save_tree_checkpoint`, :func:`load_tree_checkpoint`), start a run afresh or from its
checkpoint (:func:`start_run`) and run their one loop of chunks (:func:`run_chunks`), one arm or
several.

A compiled learner's runner is a pytree of arrays (parameters, optimiser state, replay buffer,
games in flight, random key, counters). Its checkpoint is one deterministic npz: the leaves in
tree order (``leaf/0000`` ...), the run's ``identity`` (JSON: what it learns on and with which
options) and its learning ``curve`` so far (JSON). A checkpoint resumes only the run whose
identity it records, and only when every leaf has the shape and type the run's fresh runner
has; the random key is a leaf, so the resumed run goes on exactly where the stopped one was.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lvibra.errors import ParameterError, PolicyFileError, TrainingInterrupted
from lvibra.io import atomic_write_bytes, deterministic_npz
from lvibra.learning.policy_file import read_npz

if TYPE_CHECKING:
    from lvibra.learning.neural.dqn import NeuralConfig  # JAX: imported only where a compiled run is

STOPPING = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals a training run stops on, after its checkpoint."""


@contextmanager
def stop_signals(catch: bool = True) -> Iterator[dict[str, int]]:
    """For the ``with`` block, catch the stopping signals into the yielded dict (``"signum"``:
    the first one caught), so the loop can stop at a clean boundary; the previous handlers come
    back after it. A signal the caller ignores (a shell's background job ignores SIGINT) stays
    ignored; with ``catch`` false (a run with nowhere to save its state) none is caught, and
    none is off the main thread (a Ray Tune trial's thread), where Python lets no handler be set."""
    stop: dict[str, int] = {}
    catch = catch and threading.current_thread() is threading.main_thread()
    caught = [s for s in STOPPING if catch and signal.getsignal(s) is not signal.SIG_IGN]
    previous = {s: signal.signal(s, lambda signum, _frame: stop.setdefault("signum", signum)) for s in caught}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _leaves(tree: Any) -> list[np.ndarray]:
    import jax

    return [np.asarray(leaf) for leaf in jax.tree.leaves(tree)]


def save_tree_checkpoint(path: Path, identity: dict[str, Any], tree: Any, curve: dict[str, list[Any]]) -> None:
    """Write ``tree``'s leaves, ``identity`` and ``curve`` to ``path`` atomically."""
    arrays = {f"leaf/{i:04d}": leaf for i, leaf in enumerate(_leaves(tree))}
    arrays["identity"] = np.array(json.dumps(identity, sort_keys=True))
    arrays["curve"] = np.array(json.dumps(curve))
    atomic_write_bytes(path, deterministic_npz(arrays))


def check_tree_checkpoint(path: Path, identity: dict[str, Any]) -> None:
    """PolicyFileError unless the checkpoint at ``path`` is of the run ``identity`` names (a
    run checks this before it builds anything)."""
    _identity_checked(read_npz(path, "checkpoint"), path, identity)


def load_tree_checkpoint(path: Path, identity: dict[str, Any], fresh: Any) -> tuple[Any, dict[str, list[Any]]]:
    """The tree and curve of the checkpoint at ``path``, shaped like ``fresh``; PolicyFileError
    when it is of another run (naming the identity keys that differ) or damaged."""
    import jax

    arrays = read_npz(path, "checkpoint")
    curve = _identity_checked(arrays, path, identity)
    want = _leaves(fresh)
    leaves = [arrays.get(f"leaf/{i:04d}") for i in range(len(want))]
    if any(got is None or got.shape != w.shape or got.dtype != w.dtype for got, w in zip(leaves, want, strict=True)):
        raise PolicyFileError(f"checkpoint {path} is damaged (its arrays do not fit this run); remove it and train afresh")
    return jax.tree.unflatten(jax.tree.structure(fresh), leaves), curve


def _identity_checked(arrays: dict[str, np.ndarray], path: Path, identity: dict[str, Any]) -> dict[str, list[Any]]:
    """The curve of a checkpoint's ``arrays`` once its identity is ``identity``."""
    try:
        recorded = json.loads(str(arrays["identity"]))
        curve = json.loads(str(arrays["curve"]))
    except (KeyError, ValueError) as exc:
        raise PolicyFileError(f"checkpoint {path} is damaged ({exc}); remove it and train afresh") from None
    if not isinstance(recorded, dict) or not isinstance(curve, dict):
        raise PolicyFileError(f"checkpoint {path} is damaged (its identity or curve is not a JSON object); remove it "
                              "and train afresh")
    if recorded != identity:
        differ = sorted(k for k in set(identity) | set(recorded) if identity.get(k) != recorded.get(k))
        raise PolicyFileError(f"checkpoint {path} is of another run (it differs in {', '.join(differ)}); train without "
                              "resume, or with the options it was written with")
    return curve


def start_run(identity: dict[str, Any], checkpoint: Path | None, resume: bool, fresh: Callable[[], Any],
              curve: dict[str, list[Any]]) -> tuple[Any, dict[str, list[Any]]]:
    """Where a compiled learner's run starts: ``fresh()`` and the empty ``curve`` or, with
    ``resume``, the runner and curve its ``checkpoint`` holds, checked to be of the run
    ``identity`` names before ``fresh`` compiles anything."""
    from lvibra.learning.tabular.checkpoint import require_checkpoint

    if resume:
        if checkpoint is None:
            raise ParameterError("resume", "needs the checkpoint path of the run to continue")
        check_tree_checkpoint(require_checkpoint(checkpoint), identity)
    runner = fresh()
    if resume:
        assert checkpoint is not None
        return load_tree_checkpoint(checkpoint, identity, runner)
    return runner, curve


def run_chunks(runner: Any, options: NeuralConfig, chunk: Callable[[Any], Any], evaluate: Callable[[Any, int], None],
               report: Callable[[Any, int], None] | None, checkpoint: Path | None, identity: dict[str, Any],
               curve: dict[str, list[Any]], checkpoint_every: float, unit: str) -> Any:
    """The one training loop of the compiled learners (started by :func:`start_run`):
    ``chunk(runner)`` until the run's ``options.chunks`` are done (a resumed runner counts its
    own), ``evaluate(runner, steps)`` about 20 times a run and after the last chunk,
    ``report(runner, steps)`` after every chunk and, with a ``checkpoint`` path, the runner, its
    ``identity`` and ``curve`` saved there every ``checkpoint_every`` seconds and, on a stopping
    signal (caught only with somewhere to save), before :class:`TrainingInterrupted` names the
    ``checkpoint`` and the ``unit`` counted. Returns the last runner."""

    def save(r: Any) -> None:
        assert checkpoint is not None
        save_tree_checkpoint(checkpoint, identity, r, curve)

    per_chunk = options.chunk * options.envs
    done = int(runner.iteration) // options.chunk
    every = max(1, options.chunks // 20)
    last_save = time.monotonic()
    with stop_signals(catch=checkpoint is not None) as stop:
        while done < options.chunks:
            if stop:
                save(runner)
                raise TrainingInterrupted(checkpoint, done * per_chunk, options.chunks * per_chunk, stop["signum"], unit)
            runner = chunk(runner)
            done += 1
            if done % every == 0 or done == options.chunks:
                evaluate(runner, done * per_chunk)
            if report is not None:
                report(runner, done * per_chunk)
            if checkpoint is not None and time.monotonic() - last_save >= checkpoint_every and done < options.chunks:
                save(runner)
                last_save = time.monotonic()
    return runner
