"""The ``lvibra`` command run in this process, seen as a shell sees it: exit status, stdout, stderr.

A fresh interpreter costs seconds of imports per call; where no process boundary is what a test
checks (signals, the launcher, a cache another process reads), :func:`lvibra` runs
:func:`lvibra.cli.entry.main` inside typer's :class:`~typer.testing.CliRunner` isolation
instead (its own stdin, stdout and stderr, the environment overrides, help at 80 columns).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from typer.testing import CliRunner

from lvibra.cli.entry import main


@dataclass(frozen=True)
class Completed:
    """What a finished command left: as :class:`subprocess.CompletedProcess` names it."""

    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str


def lvibra(*args: str, cwd: Path | str | None = None, env: Mapping[str, str | None] | None = None,
           input: str | None = None) -> Completed:
    """Run ``lvibra ARGS`` here, from folder ``cwd`` (default: this one) with ``env`` overriding
    the environment; a crash is raised, as a traceback would fail a test of the real command."""
    runner = CliRunner()
    before = Path.cwd()
    with runner.isolation(input=input, env=env) as (stdout, stderr, _):
        code = 0
        try:
            if cwd is not None:
                os.chdir(cwd)
            main(list(args))
        except SystemExit as exited:
            code = exited.code if isinstance(exited.code, int) else (0 if exited.code is None else 1)
        finally:
            os.chdir(before)
            sys.stdout.flush()
            sys.stderr.flush()
        out, err = stdout.getvalue().decode(), stderr.getvalue().decode("utf-8", "backslashreplace")
    return Completed(args, code, out, err)


def launched(*args: str, cwd: Path | str | None = None, env: Mapping[str, str] | None = None,
             timeout: float = 300) -> subprocess.CompletedProcess:
    """The command as a shell starts it: ``python -m lvibra.cli`` in a fresh interpreter, with
    ``env`` overriding the environment (where the process is what a test checks: the launcher,
    a crash that must not take the suite with it, a cache another process reads, a Ray that
    this process has not started)."""
    return subprocess.run([sys.executable, "-m", "lvibra.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, **env} if env else None, timeout=timeout)
