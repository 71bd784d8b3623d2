"""A campaign stopped by a signal: the command's one line and exit status, no output file, and
no worker or Ray process left behind (pool workers end with their coordinator; Ray is shut down
before the command exits)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

# slow: commands in their own processes, stopped by signals
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process table (Linux)")]


def _session(sid: int) -> list[str]:
    """The command lines of the processes of session ``sid``."""
    out = subprocess.run(["ps", "-ww", "-s", str(sid), "-o", "args="], capture_output=True, text=True, check=False).stdout
    return [line for line in out.splitlines() if line.strip()]


def _wait_for(process: subprocess.Popen, word: str, count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while sum(word in line for line in _session(process.pid)) < count:
        assert process.poll() is None, f"it ended first: {process.communicate()}"
        assert time.monotonic() < deadline, f"no {count} {word!r} processes: {_session(process.pid)}"
        time.sleep(0.05)


@pytest.mark.parametrize("backend, sig, word, count, then", [
    ("pool", signal.SIGINT, "multiprocessing.spawn", 2, 1.0),  # its workers run chunks
    ("ray", signal.SIGTERM, "ray::", 2, 1.0),
    ("ray", signal.SIGTERM, "raylet", 1, 0.0),  # while Ray starts (it sets handlers of its own then)
], ids=["pool-SIGINT", "ray-SIGTERM", "ray-SIGTERM-starting"])
def test_a_stopped_campaign_leaves_nothing_running(tmp_path, backend, sig, word, count, then):
    out = tmp_path / "campaign.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "lvibra.cli", "audit", "--episodes", "40", "--rows", "2", "--cols", "2", "--chunk", "2",
         "--backend", backend, "--workers", "2", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        _wait_for(process, word, count)
        time.sleep(then)
        if sig == signal.SIGINT:
            os.killpg(process.pid, sig)  # Ctrl-C: the whole foreground group gets it
        else:
            process.send_signal(sig)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    code, line = {signal.SIGINT: (130, "lvibra: interrupted"), signal.SIGTERM: (143, "lvibra: terminated")}[sig]
    assert process.returncode == code, err
    assert err.strip().splitlines()[-1] == line and "Traceback" not in err and "Warning" not in err, err
    assert not out.exists()
    deadline = time.monotonic() + 20
    while _session(process.pid):
        assert time.monotonic() < deadline, f"left running: {_session(process.pid)}"
        time.sleep(0.1)


def _files(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_stopped_sweep_leaves_nothing_running_and_resumes(tmp_path):
    """SIGTERM mid-sweep on the pool: the workers end with the command (a training run in a
    worker catches SIGTERM to save its checkpoint; the worker must not go on to the next run),
    nothing is written after the exit, and the same command finishes the sweep."""
    out = tmp_path / "sweep"
    args = [sys.executable, "-m", "lvibra.cli", "sweep", "-o", str(out), "--sizes", "2x3", "--seeds", "0-3",
            "--episodes", "300000", "--tables", "30", "--backend", "pool", "--workers", "2"]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for(process, "multiprocessing.spawn", 2)
        time.sleep(1.0)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 143 and err.strip().splitlines()[-1] == "lvibra: terminated", err
    deadline = time.monotonic() + 20
    while _session(process.pid):
        assert time.monotonic() < deadline, f"left running: {_session(process.pid)}"
        time.sleep(0.1)
    before = _files(out)
    time.sleep(2.0)
    assert _files(out) == before  # nobody writes after the command ended
    assert not (out / "results.csv").exists()
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert len((out / "results.csv").read_text().splitlines()) == 1 + 4
