"""lvibra's exceptions: one root, one subclass per concept.

Every message names the offending value, the allowed set or bound, and the unit, so that the
CLI can print it as the one line a user reads.
"""

from __future__ import annotations

from typing import Any


class LvibraError(Exception):
    """Root of every error lvibra raises on purpose.

    Every one pickles as it is, whatever its constructor takes, so an error raised in a
    worker process (``lvibra.scale``) reaches the command that started it whole."""

    def __reduce__(self) -> tuple[Any, ...]:
        return _rebuild, (type(self), self.args, self.__dict__)


def _rebuild(cls: type[LvibraError], args: tuple[Any, ...], state: dict[str, Any]) -> LvibraError:
    error = cls.__new__(cls)
    Exception.__init__(error, *args)
    error.__dict__.update(state)
    return error


class CellSpecError(LvibraError):
    """A cell file (or a grid override) is invalid.

    Attributes:
        field: dotted path of the offending field, e.g. ``"grid.pitch"`` ("" for the file).
        source: the file it came from, when there is one.
    """

    def __init__(self, message: str, field: str = "", source: str | None = None) -> None:
        self.field = field
        self.source = source
        self.detail = message
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{message}")

    def with_source(self, source: str) -> CellSpecError:
        """The same error, attributed to the file ``source``."""
        return CellSpecError(self.detail, field=self.field, source=source)


class RobotModelError(LvibraError):
    """The robot description (URDF, SRDF, frames, joints) cannot be loaded as configured."""


class UnreachablePoseError(LvibraError):
    """Inverse kinematics found no joint configuration for a location's pose.

    Attributes:
        location: the location name ("c3", "pack", "via ...").
        position_error_m: best residual position error [m].
        rotation_error_rad: best residual orientation error [rad].
        iterations: iterations spent over all seeds.
        field: the cell-file field that placed this pose, when one did.
    """

    def __init__(
        self,
        location: str,
        position_error_m: float,
        rotation_error_rad: float,
        iterations: int,
        seeds: int,
        field: str = "",
        target_xyz: Any = None,
    ) -> None:
        self.location = location
        self.position_error_m = position_error_m
        self.rotation_error_rad = rotation_error_rad
        self.iterations = iterations
        self.field = field
        where = f" (set by {field})" if field else ""
        at = ""
        if target_xyz is not None:
            at = " at [" + ", ".join(f"{v:.3f}" for v in target_xyz) + "] m"
        super().__init__(
            f"location {location!r}{where}{at} is unreachable: best residual "
            f"{position_error_m * 1000:.1f} mm and {rotation_error_rad:.3f} rad after "
            f"{iterations} iterations from {seeds} seeds (need <= 1 mm and 0.01 rad)"
        )


class MotionError(LvibraError):
    """Ruckig could not compute a trajectory (invalid input or no solution)."""


class CollisionError(LvibraError):
    """A motion collides and no via-pose alternative is collision-free.

    Attributes:
        primitive: the motion's label, e.g. ``"move c0->c3"``.
        pair: the two colliding objects' names.
    """

    def __init__(self, primitive: str, pair: tuple[str, str], detail: str = "") -> None:
        self.primitive = primitive
        self.pair = pair
        extra = f"; {detail}" if detail else ""
        super().__init__(
            f"{primitive}: {pair[0]} collides with {pair[1]} and no via pose "
            f"(lift, transfer, descend) avoids it{extra}"
        )


class CacheError(LvibraError):
    """A cached motion model or a trajectory file cannot be read."""


class CacheWarning(UserWarning):
    """The motion-model cache could not be used (a damaged entry, an unusable folder); the
    command goes on without it: the cache is only a cache."""


class TrajectoryFormatError(LvibraError):
    """A trajectory file does not follow lvibra's trajectory JSON/CSV format."""


class TimelineFormatError(LvibraError):
    """A file is not a timeline JSON lvibra wrote."""


class PolicyFileError(LvibraError):
    """A policy file or a training checkpoint is damaged or does not match its use."""


class OutputError(LvibraError):
    """A file cannot be written where it was asked for (no such folder, not a regular file)."""


class OutputInUseError(OutputError):
    """Another training run is writing the same output (it holds the output's lock).

    Attributes:
        output: the output both runs asked for.
        lock: the lock file the other run holds.
    """

    def __init__(self, output: Any, lock: Any) -> None:
        self.output = output
        self.lock = lock
        super().__init__(
            f"another training run is writing {output} and its checkpoint (it holds the lock {lock}); "
            "wait for it to end, or write this run's policy to another file"
        )


class TrainingInterrupted(LvibraError):
    """Training stopped on a signal; the checkpoint it wrote can be resumed.

    Attributes:
        checkpoint: the checkpoint file written before stopping.
        started: episodes (or ``unit``) started by then.
        episodes: episodes (or ``unit``) the run was asked for.
        signum: the signal (SIGINT or SIGTERM).
        unit: what the run counts: episodes, environment steps, decisions.
    """

    def __init__(self, checkpoint: Any, started: int, episodes: int, signum: int, unit: str = "episodes") -> None:
        self.checkpoint = checkpoint
        self.started = started
        self.episodes = episodes
        self.signum = signum
        self.unit = unit
        super().__init__(
            f"interrupted after {started} of {episodes} {unit}; checkpoint saved to "
            f"{checkpoint}; run the same training again with resume to continue"
        )


class StopRequested(Exception):
    """Internal: raised inside a training loop when its ``should_stop`` says so, at a clean
    boundary. Not an :class:`LvibraError`: the training entry point turns it into
    :class:`TrainingInterrupted`. ``state`` is the training state it stopped in."""

    state: Any = None


class ParameterError(LvibraError):
    """A library parameter has a value it cannot take.

    The message starts with the parameter's own name (``solver 'x' is unknown; use one of:
    exact, greedy``); a front end that spells the parameter differently (the CLI's
    ``--solver``) replaces that name with its own, using ``parameter`` and ``detail``.

    Attributes:
        parameter: the parameter's name in the library, e.g. ``"solver"``.
        detail: the message after the name.
    """

    def __init__(self, parameter: str, detail: str) -> None:
        self.parameter = parameter
        self.detail = detail
        super().__init__(f"{parameter} {detail}")


class WorkerLost(LvibraError):
    """The workers of a distributed job kept dying: a piece of it could not be computed within
    its retries (the command exits 1: nothing was wrong with its input)."""
