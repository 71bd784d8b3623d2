"""What the ``lvibra`` command runs first: signal handling, before anything heavy is imported.

From here on, Ctrl-C (SIGINT), SIGTERM and SIGHUP (the terminal closed) end the command at once
with one line on stderr and exit status 130, 143 or 129 (128 + the signal's number, as a shell
reports a death by that signal), whatever it is doing, importing included. Files are written
atomically and the temporary files of writes in progress (and a training run's lock) are
removed first, so a signal leaves every file whole: the old one or the new one. A training run
catches the same signals itself and writes its checkpoint before it stops. A signal the parent
process ignores (as a shell does SIGINT for a background job) stays ignored.

The handler exits from where it runs rather than raising: an exception raised in a signal
handler is swallowed when it lands in a C extension's callback (FCL's distance callback does
that), and typer turns a KeyboardInterrupt into a silent exit.
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

_STOPPED = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated", signal.SIGHUP: "hung up"}
"""The signals that stop a command, and the word its last line says."""


def _stop(signum: int, frame: FrameType | None) -> None:
    for other in _STOPPED:  # a second signal must not cut this short
        signal.signal(other, signal.SIG_IGN)
    # lvibra.io is loaded once anything could have been written; a signal during its own import
    # finds it partly initialised, without the function yet and with nothing to remove
    discard = getattr(sys.modules.get("lvibra.io"), "discard_temporary_files", None)
    if discard is not None:
        discard()
    try:
        os.write(2, f"lvibra: {_STOPPED[signal.Signals(signum)]}\n".encode())
    except OSError:  # stderr closed: the status still says what happened
        pass
    os._exit(128 + signum)


def main(argv: list[str] | None = None) -> None:
    """The ``lvibra`` command: exits 0 on success, 2 on a usage or input error, 130 on SIGINT,
    143 on SIGTERM and 129 on SIGHUP."""
    for signum in _STOPPED:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, _stop)
    from lvibra.cli.entry import main as run

    run(argv)
