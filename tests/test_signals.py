"""Signals at random moments: SIGINT exits 130, SIGTERM 143 with one line and no traceback,
whatever the command is doing (importing, building the motion model, writing the cache,
training, simulating, writing its outputs); every file that existed before is unchanged but
those the run said it wrote (whole new files), no temporary file is left behind, and the cache
still serves the next run.

SIGHUP (the terminal closed) stops a command the same way, with 129. Each trial waits until the
process catches all three (read from ``/proc``: the command's own handlers are in place; before
that the interpreter itself is still starting), then sleeps a seeded random time and sends the
signal.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli import launched

# slow: commands in their own processes, stopped by signals
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads /proc (Linux)")]

COMMANDS = {
    # A cold cache each: the signal lands in imports, IK, Ruckig, FCL or the cache write (its
    # seeds send it 1.01 s and 0.16 s in; the 3x3 build takes 2.5 s here, 4x4 7.7 s).
    "cell show": (["cell", "show", "--rows", "3", "--cols", "3"], True),
    # Work for several seconds even on a fast machine: the signal comes within 1.2 s.
    "train": (["train", "--episodes", "3000000", "-o", "{out}/p.npz", "--curve", "{out}/c.png"], True),
    "export-model": (["cell", "export-model", "-o", "{out}/m.json", "--trajectories", "{out}/t.csv"], True),
    # A warm cache: the signal lands in the society's simulation or the exports.
    # 3x3, so that it runs for seconds even on a fast machine (the signal comes within 1.2 s).
    "simulate": (["simulate", "--rows", "3", "--cols", "3", "--table", "PT,T,PT;P,PT,P;T,P,PT", "--humans", "60",
                  "--seed", "3", "--timeline", "{out}/t.json", "--gantt", "{out}/g.png", "--export", "{out}/x.csv"],
                 False),
}
STOPPED = {signal.SIGINT: (130, "lvibra: interrupted"), signal.SIGTERM: (143, "lvibra: terminated"),
           signal.SIGHUP: (129, "lvibra: hung up")}


def _catches_them(pid: int) -> bool:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            caught = int(line.split()[1], 16)
            return all(caught >> (sig - 1) & 1 for sig in STOPPED)
    return False


def _ready(process: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not _catches_them(process.pid):
        assert process.poll() is None and time.monotonic() < deadline, "the command never set its handlers"
        time.sleep(0.001)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    cache = tmp_path_factory.mktemp("warm-cache")
    env = {**os.environ, "LVIBRA_CACHE_DIR": str(cache)}
    for grid in (["--rows", "2", "--cols", "2"], ["--rows", "3", "--cols", "3"]):
        assert launched("cell", "show", *grid, env=env).returncode == 0
    return cache


TRIALS = [(name, sig, seed) for seed, (name, sig) in enumerate(
    [(name, sig) for name in COMMANDS for sig in (signal.SIGINT, signal.SIGTERM)]
    + [("train", signal.SIGHUP), ("simulate", signal.SIGHUP)]
)]


@pytest.mark.parametrize(("name", "sig", "seed"), TRIALS, ids=[f"{n}-{s.name}" for n, s, _ in TRIALS])
def test_a_signal_at_a_random_moment_stops_cleanly(name, sig, seed, tmp_path, warm_cache):
    args, cold = COMMANDS[name]
    out = tmp_path / "out"
    out.mkdir()
    for filename in ("p.npz", "t.json", "m.json", "t.csv", "x.csv", "c.png", "g.png"):
        (out / filename).write_bytes(f"the user's own {filename}\n".encode())  # must survive
    before = _snapshot(out)
    cache = tmp_path / "cache" if cold else warm_cache
    cache_before = _snapshot(cache) if cache.exists() else {}
    env = {**os.environ, "LVIBRA_CACHE_DIR": str(cache)}
    argv = [a.format(out=out) for a in args]
    process = subprocess.Popen([sys.executable, "-m", "lvibra.cli", *argv], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    _ready(process)
    time.sleep(random.Random(seed).uniform(0.0, 1.2))
    process.send_signal(sig)
    _, err = process.communicate(timeout=120)

    assert "Traceback" not in err, err
    assert process.returncode != 0, f"{name} finished before the signal; give it more work"
    status, last = STOPPED[sig]
    lines = err.strip().splitlines() or [f"(no stderr, status {process.returncode})"]
    after = _snapshot(out)
    if name == "train" and lines[-1].startswith("lvibra: stopped:"):
        assert process.returncode == status and "--resume" in lines[-1]
        assert after.pop("p.npz.checkpoint.npz")[:2] == b"PK"
    else:
        assert (process.returncode, lines[-1]) == (status, last), err
    for line in lines:  # what it wrote is whole and new
        if line.startswith("wrote "):
            written = line.split()[1].rstrip(":")
            assert after[Path(written).name] != before.pop(Path(written).name)
            after.pop(Path(written).name)
    assert after == before, "a file that existed before changed, or a temporary file was left"
    assert not [p for p in (cache.rglob("*") if cache.exists() else ()) if p.name.endswith(".tmp")]
    for entry, data in cache_before.items():
        assert (cache / entry).read_bytes() == data

    if cold:  # the cache a signal cut into still serves: the next run succeeds without a warning
        grid = argv[2:6] if name == "cell show" else []
        again = launched("cell", "show", *grid, env=env)
        assert again.returncode == 0 and "warning" not in again.stderr, again.stderr


def test_a_signal_while_lvibra_io_is_being_imported_stops_cleanly():
    # the moment CI once caught: lvibra.io is in sys.modules but not yet run as far as its functions
    code = ("import sys, types; sys.modules['lvibra.io'] = types.ModuleType('lvibra.io'); "
            "from lvibra.cli.launch import _stop; _stop(15, None)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (143, "lvibra: terminated\n")


def test_a_stopped_run_says_what_it_counts(monkeypatch, capsys):
    # The neural runs count environment steps or decisions, not episodes: the line says so.
    from lvibra.cli import entry
    from lvibra.errors import TrainingInterrupted

    def interrupted(**_kwargs):
        raise TrainingInterrupted("p.npz.checkpoint.npz", 12800, 64000, signal.SIGTERM, "decisions")

    monkeypatch.setattr(entry, "command", lambda: interrupted)  # the command main() runs
    with pytest.raises(SystemExit) as stopped:
        entry.main([])
    assert stopped.value.code == 128 + signal.SIGTERM
    assert capsys.readouterr().err == ("lvibra: stopped: interrupted after 12800 of 64000 decisions; checkpoint saved "
                                       "to p.npz.checkpoint.npz; run the same command with --resume to continue\n")
