"""Where the chunks of a distributed job run: Ray tasks, a local process pool, or this process.

A job is a list of chunks and one function; ``fn(shared, chunk)`` computes a chunk's result
from the job's ``shared`` payload (a policy file's bytes, a cell's name) and the chunk alone.
Chunks are fixed by the job (their size and seeds never depend on the workers), results come
back in chunk order, so a job gives the same bytes with Ray, with the pool, in this process and
with any number of workers.

- **Ray** (``pip install "lvibra[ray]"``): each chunk is a Ray task of one CPU, retried by Ray
  when its worker dies (``max_retries``); ``shared`` is put in the object store once. Without an
  address, ``ray.init`` starts Ray on this machine with ``workers`` CPUs; with one (``auto`` or
  ``ray://head:10001``), it joins that cluster, whose nodes must have lvibra installed.
- **Pool**: ``workers`` processes (spawned: JAX and Pinocchio do not survive a fork), each given
  ``shared`` once. When a worker dies the pool breaks; its unfinished chunks run again on a new
  pool, up to ``retries`` times.
- **Local**: this process, one chunk after the other (the peer the benchmarks measure against).
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from lvibra.errors import LvibraError, ParameterError, WorkerLost

RETRIES = 3
"""Times a chunk runs again after its worker died."""
OVERSUBSCRIBE = 4
"""Most workers per CPU of this machine a job may ask for."""
CONNECT_TIMEOUT_S = 10.0
"""How long to try to reach a Ray cluster's address [s]."""


class Backend(StrEnum):
    """Where a job's chunks run."""

    AUTO = "auto"
    """Ray when it is installed, else the process pool."""
    RAY = "ray"
    POOL = "pool"
    LOCAL = "local"
    """This process, no workers."""


def ray_installed() -> bool:
    """Whether Ray can be imported (found, not imported: see :func:`import_ray`)."""
    import importlib.util

    return importlib.util.find_spec("ray") is not None


def import_ray() -> Any:
    """The ``ray`` module, imported as lvibra needs it: without Ray's C++ failure-signal
    handler, which would otherwise take SIGTERM from this process's own handler and dump a
    stack trace (Ray reads the switch once, when it is first imported)."""
    os.environ.setdefault("RAY_DISABLE_FAILURE_SIGNAL_HANDLER", "1")
    import ray

    return ray


@dataclass(frozen=True)
class Runner:
    """How to run a job's chunks (see the module docstring)."""

    backend: Backend | str = Backend.AUTO
    workers: int | None = None
    """Processes or Ray CPUs on this machine (default: every CPU); with a Ray address, the
    cluster's CPUs and this is ignored."""
    address: str | None = None
    """A Ray cluster to join (``auto``, ``ray://head:10001``); None starts Ray here."""
    retries: int = RETRIES

    def __post_init__(self) -> None:
        try:
            backend = Backend(self.backend)
        except ValueError:
            raise ParameterError("backend", f"must be one of {', '.join(b.value for b in Backend)}, "
                                 f"not {self.backend!r}") from None
        if backend is Backend.AUTO:
            backend = Backend.RAY if (self.address is not None or ray_installed()) else Backend.POOL
        if backend is Backend.RAY and not ray_installed():
            raise ParameterError("backend", 'ray needs Ray: pip install "lvibra[ray]" (or use the pool backend)')
        if self.address is not None and backend is not Backend.RAY:
            raise ParameterError("address", f"is a Ray cluster's; the {backend.value} backend runs on this machine")
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise ParameterError("workers", f"must be a whole number >= 1, not {self.workers!r}")
        cpus = os.cpu_count() or 1
        if self.workers is not None and self.address is None and self.workers > OVERSUBSCRIBE * cpus:
            raise ParameterError("workers", f"= {self.workers} is more than {OVERSUBSCRIBE} per CPU of this machine "
                                 f"({cpus} CPUs; each worker holds a motion model); use at most {OVERSUBSCRIBE * cpus}")
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
            raise ParameterError("retries", f"must be a whole number >= 0, not {self.retries!r}")
        object.__setattr__(self, "backend", backend)

    @property
    def n_workers(self) -> int:
        """Workers on this machine (1 for the local backend)."""
        if self.backend is Backend.LOCAL:
            return 1
        return self.workers if self.workers is not None else (os.cpu_count() or 1)

    def describe(self) -> str:
        """One line for the status output: where the chunks run."""
        if self.backend is Backend.RAY:
            return f"Ray cluster at {self.address}" if self.address else f"Ray on this machine, {self.n_workers} CPUs"
        if self.backend is Backend.POOL:
            return f"a pool of {self.n_workers} processes"
        return "this process"

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, chunks: Sequence[Any],
            progress: Callable[[int, Any], None] | None = None,
            started: Callable[[], None] | None = None) -> list[Any]:
        """``[fn(shared, c) for c in chunks]``, run where this runner says; ``started()`` is
        called once the workers are there (Ray reached), ``progress(i, result)`` in this
        process as chunk i finishes (in any order)."""
        if not chunks:
            return []
        if self.backend is Backend.RAY:
            return _map_ray(self, fn, shared, chunks, progress, started)
        if self.backend is Backend.POOL:
            return _map_pool(self, fn, shared, chunks, progress, started)
        if started is not None:
            started()
        results = []
        for i, chunk in enumerate(chunks):
            results.append(fn(shared, chunk))
            if progress is not None:
                progress(i, results[-1])
        return results

    def map_counted(self, fn: Callable[[Any, Any], Any], shared: Any, chunks: Sequence[Any],
                    progress: Callable[[int, int], None] | None = None) -> list[Any]:
        """:meth:`map`, with ``progress(done, total)`` counting the chunks' items (tables,
        episodes): 0 once the workers are there, then as each chunk finishes."""
        total, done = sum(len(c) for c in chunks), [0]

        def finished(i: int, _result: Any) -> None:
            done[0] += len(chunks[i])
            if progress is not None:
                progress(done[0], total)

        return self.map(fn, shared, chunks, finished, None if progress is None else lambda: progress(0, total))


_SHARED: list[Any] = []
"""A pool worker's copy of its job's shared payload."""


def _set_shared(shared: Any) -> None:
    """A pool worker's start: keep the job's payload; end with the process that started it."""
    _SHARED[:] = [shared]
    # Ctrl-C reaches the whole process group: the coordinator ends the job, not its workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # SIGKILL when the coordinator dies, however it dies: not SIGTERM, which a training run
    # catches to save its checkpoint and go on to the next run (a sweep's run resumes from
    # the checkpoint it saves every 30 s).
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() == 1:  # it died before the line above
            os._exit(1)


TRACKER_QUIET = "ignore::UserWarning:multiprocessing.resource_tracker"
"""The warning filter the resource tracker is started with (it takes this process's -W options)."""
PR_SET_PDEATHSIG = 1
"""prctl(2): the signal a process gets when its parent ends."""
PR_SET_CHILD_SUBREAPER = 36
"""prctl(2): orphaned descendants are reparented to this process, not to init."""


def _call_shared(fn: Callable[[Any, Any], Any], chunk: Any) -> Any:
    return fn(_SHARED[0], chunk)


def _map_pool(runner: Runner, fn: Callable[[Any, Any], Any], shared: Any, chunks: Sequence[Any],
              progress: Callable[[int, Any], None] | None, started: Callable[[], None] | None) -> list[Any]:
    results: dict[int, Any] = {}
    context = multiprocessing.get_context("spawn")
    # The pool's queues register semaphores with multiprocessing's resource tracker, which
    # removes them and warns about them when this process is stopped by a signal; the removal
    # is the point, the warning only noise after lvibra's one line.
    if TRACKER_QUIET not in sys.warnoptions:
        sys.warnoptions.append(TRACKER_QUIET)
    for attempt in range(runner.retries + 1):
        todo = [i for i in range(len(chunks)) if i not in results]
        # Ctrl-C reaches the whole process group, the workers too, even while they start: they
        # are started with SIGINT ignored (an ignored signal stays ignored across exec, and
        # Python keeps it so), for the milliseconds the spawning takes.
        main = threading.current_thread() is threading.main_thread()  # only it may set handlers
        handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            pool = ProcessPoolExecutor(min(runner.n_workers, len(todo)), context, _set_shared, (shared,))
            futures = {pool.submit(_call_shared, fn, chunks[i]): i for i in todo}  # spawns the workers
        finally:
            if main:
                signal.signal(signal.SIGINT, handler)
        if started is not None and attempt == 0:
            started()
        try:
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    results[futures[future]] = future.result()  # a chunk's own error propagates
                    if progress is not None:
                        progress(futures[future], results[futures[future]])
            break
        except BrokenProcessPool:
            if attempt == runner.retries:
                raise WorkerLost(f"pool workers died {runner.retries + 1} times; {len(chunks) - len(results)} "
                                 f"of {len(chunks)} chunks were not computed") from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return [results[i] for i in range(len(chunks))]


def _ray_call(fn: Callable[[Any, Any], Any], shared: Any, chunk: Any) -> Any:
    return fn(shared, chunk)


def _map_ray(runner: Runner, fn: Callable[[Any, Any], Any], shared: Any, chunks: Sequence[Any],
             progress: Callable[[int, Any], None] | None, started: Callable[[], None] | None) -> list[Any]:
    ray = import_ray()

    with ray_session(runner):
        if started is not None:
            started()
        task = ray.remote(num_cpus=1, max_retries=runner.retries, retry_exceptions=False)(_ray_call)
        fn_ref, shared_ref = ray.put(fn), ray.put(shared)
        refs = [task.remote(fn_ref, shared_ref, chunk) for chunk in chunks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: dict[int, Any] = {}
        pending = list(refs)
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                try:
                    results[index[ref]] = ray.get(ref)
                except ray.exceptions.RayTaskError as error:  # the chunk's own error, raised again here
                    cause = lvibra_cause(error)
                    if cause is not None:
                        raise cause from None
                    raise WorkerLost(f"chunk {index[ref]} failed in its worker: "
                                     f"{_first_line(getattr(error, 'cause', None) or error)}") from None
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as error:
                    raise WorkerLost(f"chunk {index[ref]}: its worker died {runner.retries + 1} times "
                                     f"({type(error).__name__})") from None
                except ray.exceptions.RayError as error:  # anything else of Ray's: one line
                    raise WorkerLost(f"chunk {index[ref]}: {type(error).__name__}: {_first_line(error)}") from None
                if progress is not None:
                    progress(index[ref], results[index[ref]])
        return [results[i] for i in range(len(chunks))]


STOPPING = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals a command stops on, whose handlers Ray's start may replace (SIGTERM's it does)."""


@contextmanager
def ray_session(runner: Runner) -> Iterator[None]:
    """Ray for the ``with`` block: the session already running, or one started here (on this
    machine with the runner's CPUs, or joining its address) and shut down after. This process's
    handlers of the stopping signals are put back once Ray has started (it installs its own),
    so Ctrl-C and SIGTERM still end a command with one line and its files whole; a signal
    shuts a Ray started here down first (a handler that exits at once would leave its agent
    processes running)."""
    ray = import_ray()

    started = not ray.is_initialized()
    if started and runner.address is not None:
        _check_reachable(runner.address)
    if started:
        handlers = {s: signal.getsignal(s) for s in STOPPING}
        ours = {s: _shutting_ray_down(h) if callable(h) else h for s, h in handlers.items()}
        _install(ours)  # a signal while Ray starts shuts down what has started
        if sys.platform.startswith("linux"):  # orphans of Ray's processes come to this one
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1)
        options: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING,
                                   "log_to_driver": False, "configure_logging": True}
        if runner.address is None:
            options["num_cpus"] = runner.n_workers
        else:
            options["address"] = runner.address
        # Ray's start sets a SIGTERM handler that raises SystemExit: undone below.
        try:
            ray.init(**options)
        except SystemExit as stop:
            handler = ours[signal.SIGTERM]
            if stop.code == signal.SIGTERM and callable(handler):
                handler(signal.SIGTERM, None)
            raise
        except (ConnectionError, TimeoutError) as error:
            _install(handlers)
            raise LvibraError(f"cannot reach the Ray cluster at {runner.address}: {_first_line(error)}") from None
        _install(ours)
    try:
        yield
    finally:
        if started:
            ray.shutdown()
            _install(handlers)


def _check_reachable(address: str) -> None:
    """LvibraError at once when nothing answers at ``address`` (HOST:PORT or ray://HOST:PORT)
    within CONNECT_TIMEOUT_S, instead of Ray's minutes of retries; ``auto`` is Ray's to find."""
    import socket

    where = address.removeprefix("ray://")
    host, _, port = where.rpartition(":")
    if address == "auto" or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:
        raise LvibraError(f"cannot reach the Ray cluster at {address}: {error.strerror or error}; start it with "
                          "ray start --head there, or leave --address out to run Ray on this machine") from None


def lvibra_cause(error: BaseException) -> LvibraError | None:
    """The LvibraError behind a Ray failure (a task's or a Tune trial's), itself rather than
    Ray's wrapper of it (which subclasses its class); None when there is none."""
    cause: BaseException | None = error
    while cause is not None and not isinstance(cause, LvibraError):
        cause = getattr(cause, "cause", None) or cause.__cause__
    while getattr(cause, "cause", None) is not None:
        cause = cause.cause  # type: ignore[union-attr]
    return cause if isinstance(cause, LvibraError) else None


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _install(handlers: dict[signal.Signals, Any]) -> None:
    for s, handler in handlers.items():
        if handler is not None:
            signal.signal(s, handler)


def _shutting_ray_down(handler: Callable[..., Any]) -> Callable[..., Any]:
    """``handler``, after shutting down the Ray started here: Ray's own shutdown, then whatever
    it started that is still there (a signal while Ray starts finds it half set up; what the
    dead processes started was handed to this one, a subreaper while Ray runs)."""

    def stop(signum: int, frame: Any) -> None:
        ray = import_ray()

        for s in STOPPING:  # a second signal must not cut the shutdown short
            signal.signal(s, signal.SIG_IGN)
        try:
            ray.shutdown()
        finally:
            for pid in _descendants(os.getpid()):
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:  # gone already
                    pass
            handler(signum, frame)

    return stop


def _descendants(root: int) -> list[int]:
    """The processes below ``root`` (from /proc; none where there is no /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.scandir("/proc") if os.path.isdir("/proc") else ():
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as stat:
                ppid = int(stat.read().rsplit(b")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out
