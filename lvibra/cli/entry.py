"""The ``lvibra`` command: runs the app and turns every error into one line and an exit status.

Errors in what the user gave (a cell file, an argument, a file) print one line on stderr and
exit with status 2; files are written atomically, so a failure never leaves half a file.
:mod:`lvibra.cli.launch` imports this module once its signal handlers are in place.
"""

from __future__ import annotations

import functools
import sys
from typing import Any

import typer

import lvibra.cli.cells  # registers robots and the cell commands
import lvibra.cli.learn  # registers paper table1 and train
import lvibra.cli.replay  # registers replay
import lvibra.cli.scale  # registers evaluate and audit
import lvibra.cli.sweep  # registers sweep
import lvibra.cli.tasks  # noqa: F401  (registers plan and simulate)
from lvibra.cli.app import FLAGS, app
from lvibra.errors import LvibraError, ParameterError, TrainingInterrupted, WorkerLost


def _say(kind: str, text: object) -> None:
    """One line on stderr, ``lvibra: <kind>: <text>``; a newline inside (a path or a key with
    one) is shown escaped, so the message stays one line."""
    line = str(text).replace("\r", "\\r").replace("\n", "\\n")
    try:
        typer.echo(f"lvibra: {kind}: {line}", err=True)
    except OSError:  # stderr full or closed: the exit status still tells
        pass


def _warn(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    _say("warning", message)


@functools.cache
def command() -> Any:
    """The app as one click command, built once per process. Calling the typer app builds it anew
    each time (some 30 ms of evaluating every command's annotations), which a process that runs
    many commands, the test suite foremost, would pay on each; the app's pretty exceptions are
    off, so typer's own call adds nothing else."""
    return typer.main.get_command(app)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit: 0 on success, 2 on a usage or input error, 128 + the signal's
    number when a training run stopped on a signal and saved its checkpoint. Signals elsewhere
    are :func:`lvibra.cli.launch.main`'s."""
    import warnings

    from typer._click.exceptions import ClickException

    warnings.showwarning = _warn  # one line on stderr, as every other message
    try:
        code = command()(args=argv, prog_name="lvibra", standalone_mode=False)
    except ClickException as exc:  # usage errors: a bad option, a missing one, a bad choice
        message = exc.format_message().replace("Value error, ", "")
        if message:
            _say("error", message)
        sys.exit(exc.exit_code)
    except TrainingInterrupted as exc:
        _say("stopped", f"interrupted after {exc.started} of {exc.episodes} {exc.unit}; checkpoint saved to "
             f"{exc.checkpoint}; run the same command with --resume to continue")
        sys.exit(128 + exc.signum)
    except WorkerLost as exc:  # the job failed, its input did not
        _say("error", exc)
        sys.exit(1)
    except ParameterError as exc:
        flag = FLAGS.get(exc.parameter, exc.parameter)
        _say("error", f"{flag} {exc.detail.removeprefix('= ')}")
        sys.exit(2)
    except LvibraError as exc:
        _say("error", exc)
        sys.exit(2)
    except OSError as exc:  # what no lvibra check wraps: the results cannot be written (stdout full)
        where = f"cannot use {exc.filename}" if exc.filename else "cannot write the results"
        _say("error", f"{where}: {exc.strerror or exc}")
        sys.exit(2)
    try:
        sys.stdout.flush()  # a full or closed stdout shows here, not at exit
    except OSError as exc:
        _say("error", f"cannot write the results: {exc.strerror or exc}")
        sys.exit(2)
    sys.exit(code if isinstance(code, int) else 0)
