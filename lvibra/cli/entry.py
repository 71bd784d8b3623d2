"""The ``lvibra`` command: runs the app and turns every error into one line and an exit status.

Errors in what the user gave (a cell file, an argument, a file) print one line on stderr and
exit with status 2; files are written atomically, so a failure never leaves half a file.
:mod:`lvibra.cli.launch` imports this module once its signal handlers are in place.
"""

from __future__ import annotations

import sys

import typer

import lvibra.cli.cells  # noqa: F401  (registers robots and the cell commands)
import lvibra.cli.learn  # noqa: F401  (registers paper table1 and train)
import lvibra.cli.tasks  # noqa: F401  (registers plan and simulate)
from lvibra.cli.app import FLAGS, app
from lvibra.errors import LvibraError, ParameterError, TrainingInterrupted


def _warn(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
    typer.echo(f"lvibra: warning: {message}", err=True)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit: 0 on success, 2 on a usage or input error, 130 (SIGINT) or 143
    (SIGTERM) when a training run stopped on the signal and saved its checkpoint. Signals elsewhere are
    :func:`lvibra.cli.launch.main`'s."""
    import warnings

    from typer._click.exceptions import ClickException

    warnings.showwarning = _warn  # one line on stderr, as every other message
    try:
        code = app(args=argv, prog_name="lvibra", standalone_mode=False)
    except ClickException as exc:  # usage errors: a bad option, a missing one, a bad choice
        message = exc.format_message().replace("Value error, ", "")
        if message:
            typer.echo(f"lvibra: error: {message}", err=True)
        sys.exit(exc.exit_code)
    except TrainingInterrupted as exc:
        typer.echo(
            f"lvibra: stopped: interrupted after {exc.started} of {exc.episodes} episodes; checkpoint "
            f"saved to {exc.checkpoint}; run the same command with --resume to continue",
            err=True,
        )
        sys.exit(128 + exc.signum)
    except ParameterError as exc:
        flag = FLAGS.get(exc.parameter, exc.parameter)
        typer.echo(f"lvibra: error: {flag} {exc.detail.removeprefix('= ')}", err=True)
        sys.exit(2)
    except LvibraError as exc:
        typer.echo(f"lvibra: error: {exc}", err=True)
        sys.exit(2)
    sys.exit(code if isinstance(code, int) else 0)
