"""Checkpoints: a damaged one is refused with one line and leaves the policy file as it was; a
checkpoint is private to the run holding its output's lock, and a dead run's lock blocks no one.

Every damaged checkpoint is a real one (a tiny paper-reward run on a 2x2 grid, interrupted)
with one thing changed.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.errors import OutputInUseError, PolicyFileError, TrainingInterrupted
from lvibra.io import deterministic_npz, read_npz
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import paper_mdp
from lvibra.learning.tabular.checkpoint import (
    checkpoint_path,
    load_checkpoint,
    lock_path,
    output_lock,
)
from lvibra.learning.tabular.progress import TrainingProgress
from lvibra.learning.tabular.train import TrainTarget, train_policy
from lvibra.motion.build import build_motion_model
from tests.cli import launched
from tests.cli import lvibra as run
from tests.hostile import assert_refused

EPISODES, SEED = 3000, 4
CLI_ARGS = ("train", "--reward", "paper", "--episodes", str(EPISODES), "--envs", "16", "--seed", str(SEED))
"""The CLI run of the batched checkpoint below."""


def paper_target() -> TrainTarget:
    """What ``lvibra train --reward paper`` trains on the panda cell's 2x2 grid."""
    spec = load_cell("panda")
    identity = RunIdentity.of(spec, "paper")
    return TrainTarget(paper_mdp(spec.n_cells, identity.shaping, spec.grid.rows, spec.grid.cols), identity)


def _interrupt_once_started(snapshot: TrainingProgress) -> None:
    if snapshot.started > 0:
        signal.raise_signal(signal.SIGINT)  # what Ctrl-C does: the run checkpoints and stops


class Run:
    """A finished run's policy file, and the checkpoint of the same run interrupted on its way."""

    def __init__(self, folder: Path, envs: int) -> None:
        self.target = paper_target()
        self.config = self.target.config(episodes=EPISODES, envs=envs, seed=SEED)
        whole = folder / "whole.npz"
        train_policy(self.target, self.config, whole)
        self.whole = whole.read_bytes()
        self.policy = b"the policy file a user already has at -o"
        cut = folder / "cut.npz"
        cut.write_bytes(self.policy)
        with pytest.raises(TrainingInterrupted):
            train_policy(self.target, self.config, cut, progress=_interrupt_once_started)
        assert cut.read_bytes() == self.policy  # an interrupted run writes only its checkpoint
        self.checkpoint = checkpoint_path(cut).read_bytes()

    def place(self, folder: Path, checkpoint: bytes) -> Path:
        """The policy file and ``checkpoint`` in ``folder``, as an interrupted run leaves them."""
        out = folder / "p.npz"
        out.write_bytes(self.policy)
        checkpoint_path(out).write_bytes(checkpoint)
        return out


@pytest.fixture(scope="module")
def batched(tmp_path_factory) -> Run:
    return Run(tmp_path_factory.mktemp("batched"), envs=16)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Run:
    return Run(tmp_path_factory.mktemp("reference"), envs=1)


def _arrays(data: bytes, tmp_path: Path) -> dict[str, np.ndarray]:
    path = tmp_path / "original.npz"
    path.write_bytes(data)
    return read_npz(path)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["batched", "reference"])
def test_a_real_checkpoint_resumes_to_the_uninterrupted_policy(which, request, tmp_path):
    made: Run = request.getfixturevalue(which)
    out = made.place(tmp_path, made.checkpoint)
    a = _arrays(made.checkpoint, tmp_path)
    assert 0 < int(a["counters"][0]) < EPISODES and len(a["curve_episode"]) > 0
    assert len(a["env_state"]) == (16 if which == "batched" else 0)
    train_policy(made.target, made.config, out, resume=True)
    assert out.read_bytes() == made.whole
    assert not checkpoint_path(out).exists() and not lock_path(out).exists()


Damage = Callable[[dict[str, np.ndarray]], None]


def _put(name: str, make: Callable[[np.ndarray], np.ndarray]) -> Damage:
    def damage(a: dict[str, np.ndarray]) -> None:
        a[name] = make(a[name])
    return damage


def _drop(*names: str) -> Damage:
    def damage(a: dict[str, np.ndarray]) -> None:
        for name in names:
            del a[name]
    return damage


def _at(name: str, index: object, value: object) -> Damage:
    def change(x: np.ndarray) -> np.ndarray:
        x = x.copy()
        x[index] = value
        return x
    return _put(name, change)


def _rng(change: Callable[[dict], object]) -> Damage:
    return _put("rng", lambda x: np.array(json.dumps(change(json.loads(str(x))))))


def _identity(change: Callable[[dict], object]) -> Damage:
    return _put("identity", lambda x: np.array(json.dumps(change(json.loads(str(x))))))


def _all_env(make: Callable[[np.ndarray], np.ndarray]) -> Damage:
    def damage(a: dict[str, np.ndarray]) -> None:
        for name in ("env_state", "env_steps", "env_return", "env_episode", "env_start"):
            a[name] = make(a[name])
    return damage


def _counters(started: int | None = None, updates: int | None = None) -> Damage:
    def change(x: np.ndarray) -> np.ndarray:
        return np.array([x[0] if started is None else started, x[1] if updates is None else updates], dtype=np.int64)
    return _put("counters", change)


S, A = 1024, 6  # the paper MDP of a 2x2 grid: 4 locations x 4^4 tables, 6 actions
DAMAGED = r"^checkpoint .*p\.npz\.checkpoint\.npz is damaged: {}.*; delete it and train afresh without resuming$"
NOT_OURS = r"^checkpoint .*p\.npz\.checkpoint\.npz is not an lvibra training checkpoint \({}.*\); delete it and train afresh without resuming$"
DAMAGES: dict[str, tuple[Damage, str]] = {
    "no q": (_drop("q"), DAMAGED.format("it has no q array")),
    "no rng": (_drop("rng"), DAMAGED.format("it has no rng array")),
    "no env arrays": (_drop("env_state", "env_steps"), DAMAGED.format("it has no env_state, env_steps arrays")),
    "no curve return": (_drop("curve_return"), DAMAGED.format("it has no curve_return array")),
    "no identity": (_drop("identity"), NOT_OURS.format("it has no identity array")),
    "q of another shape": (_put("q", lambda q: q[:, :-1]), DAMAGED.format(r"q has shape \(1024, 5\), the run's MDP \(1024, 6\)")),
    "q transposed": (_put("q", lambda q: q.T.copy()), DAMAGED.format(r"q has shape \(6, 1024\)")),
    "q of integers": (_put("q", lambda q: q.astype(np.int64)), DAMAGED.format("q holds int64, not float64")),
    "q of float32": (_put("q", lambda q: q.astype(np.float32)), DAMAGED.format("q holds float32, not float64")),
    "q all NaN": (_put("q", lambda q: np.full_like(q, np.nan)), DAMAGED.format(f"q holds {S * A} NaN or infinite values on valid actions")),
    "q one NaN": (_at("q", (5, 2), np.nan), DAMAGED.format("q holds 1 NaN or infinite values on valid actions")),
    "q +inf": (_at("q", (0, 0), np.inf), DAMAGED.format("q holds 1 NaN")),
    "q -inf on a valid action": (_at("q", (S - 1, A - 1), -np.inf), DAMAGED.format("q holds 1 NaN")),
    "visits of another shape": (_put("visits", lambda v: v[:-1]), DAMAGED.format(r"visits has shape \(1023, 6\)")),
    "visits of floats": (_put("visits", lambda v: v.astype(float)), DAMAGED.format("visits holds float64, not integers")),
    "visits negative": (_at("visits", (3, 1), -7), DAMAGED.format(r"visits hold -7\.\.")),
    "rng not JSON": (_put("rng", lambda _: np.array("{not json")), DAMAGED.format("rng is not the state of a PCG64 generator")),
    "rng a JSON list": (_rng(lambda _: [1, 2]), DAMAGED.format(r"rng is not the state of a PCG64 generator, numpy.s default \(state must be a dict")),
    "rng of another generator": (_rng(lambda st: {**st, "bit_generator": "MT19937"}), DAMAGED.format("rng is not the state of a PCG64")),
    "rng state text": (_rng(lambda st: {**st, "state": {"state": "x", "inc": 1}}), DAMAGED.format("rng is not the state of a PCG64")),
    "rng state negative": (_rng(lambda st: {**st, "state": {"state": -1, "inc": 1}}), DAMAGED.format("rng is not the state of a PCG64")),
    "rng without a key": (_rng(lambda st: {k: v for k, v in st.items() if k != "has_uint32"}), DAMAGED.format("rng is not the state of a PCG64")),
    "rng a number": (_put("rng", lambda _: np.array(3.0)), DAMAGED.format("rng holds float64, not text")),
    "rng an array of texts": (_put("rng", lambda x: np.array([str(x), str(x)])), DAMAGED.format(r"rng is an array of shape \(2,\)")),
    "started negative": (_counters(started=-1), DAMAGED.format(r"it has started -1 episodes, not in \[0, 3000\]")),
    "started beyond the episodes": (_counters(started=EPISODES + 1), DAMAGED.format("it has started 3001 episodes")),
    "updates negative": (_counters(updates=-1), DAMAGED.format("it counts -1 Q-updates, not >= 0")),
    "fewer updates than visits": (_counters(updates=0), DAMAGED.format("it counts 0 Q-updates, fewer than the")),
    "counters of one value": (_put("counters", lambda c: c[:1]), DAMAGED.format(r"counters has shape \(1,\), not \(2,\)")),
    "counters of floats": (_put("counters", lambda c: c.astype(float)), DAMAGED.format("counters holds float64, not integers")),
    "env arrays of two lengths": (_put("env_state", lambda x: np.append(x, 0)), DAMAGED.format("the arrays of the episodes in flight .* are not 1-d of one length")),
    "more slots than envs": (_all_env(lambda x: np.append(x, np.zeros(1, x.dtype))), DAMAGED.format("it holds 17 episodes in flight, a run of 16 parallel episodes has 16")),
    "env arrays 2-d": (_all_env(lambda x: x.reshape(4, 4)), DAMAGED.format("the arrays of the episodes in flight .* are not 1-d of one length")),
    "env state out of range": (_at("env_state", 3, S), DAMAGED.format(r"env_state holds .*1024, outside \[0, 1024\)")),
    "env start negative": (_at("env_start", 0, -2), DAMAGED.format(r"env_start holds -2\.\.")),
    "env episode not started": (_at("env_episode", 0, EPISODES * 2), DAMAGED.format(r"env_episode holds .*6000, outside \[-1, ")),
    "env steps negative": (_at("env_steps", 1, -1), DAMAGED.format("env_steps holds -1")),
    "env steps beyond the limit": (_at("env_steps", 1, 10_000), DAMAGED.format(r"env_steps holds .*10000, outside \[0, 51\)")),
    "env return NaN": (_at("env_return", 2, np.nan), DAMAGED.format("env_return holds NaN")),
    "two slots one episode": (_put("env_episode", lambda e: np.where(np.arange(len(e)) == 1, e[0], e)), DAMAGED.format("two slots of env_episode run the same episode")),
    "an idle slot with episodes to start": (_at("env_episode", 0, -1), DAMAGED.format("a slot is idle with")),
    "curve arrays of two lengths": (_put("curve_done", lambda x: x[:-1]), DAMAGED.format(r"the arrays of the learning curve .* are not 1-d of one length")),
    "curve unsorted": (_put("curve_episode", lambda x: x[::-1].copy()), DAMAGED.format("curve_episode is not increasing multiples of 1")),
    "curve episode not started": (_at("curve_episode", -1, EPISODES), DAMAGED.format(r"curve_episode holds .*3000, outside \[0, ")),
    "curve done of integers": (_put("curve_done", lambda x: x.astype(np.int64)), DAMAGED.format("curve_done holds int64, not bool")),
    "curve start out of range": (_at("curve_start", 0, S + 5), DAMAGED.format(r"curve_start holds .*1029")),
    "curve return inf": (_at("curve_return", 0, np.inf), DAMAGED.format("curve_return holds NaN or infinite")),
    "identity not JSON": (_put("identity", lambda _: np.array("{")), NOT_OURS.format("its identity is not JSON: Expecting property name")),
    "identity a JSON list": (_identity(lambda _: [1]), NOT_OURS.format("its identity records no run options")),
    "identity without options": (_identity(lambda d: {k: v for k, v in d.items() if k != "config"}), NOT_OURS.format("its identity records no run options")),
    "identity of another grid": (_identity(lambda d: {**d, "rows": "2"}), r"is for rows = '2', this run has 2; resume with the options"),
    "options of another run": (_identity(lambda d: {**d, "config": {**d["config"], "envs": "16"}}), r"was written with envs = '16', this run has 16"),
}


@pytest.mark.parametrize("kind", sorted(DAMAGES))
def test_a_damaged_checkpoint_is_refused_and_the_policy_file_kept(kind, batched, tmp_path):
    damage, message = DAMAGES[kind]
    a = _arrays(batched.checkpoint, tmp_path)
    damage(a)
    data = deterministic_npz(a)
    out = batched.place(tmp_path, data)
    with pytest.raises(PolicyFileError, match=message) as caught:
        train_policy(batched.target, batched.config, out, resume=True)
    assert "\n" not in str(caught.value)
    assert out.read_bytes() == batched.policy and checkpoint_path(out).read_bytes() == data
    assert not lock_path(out).exists()


@pytest.mark.parametrize(
    ("kind", "message"),
    [("q all NaN", "q holds 6144 NaN"), ("more slots than envs", "it holds 1 episodes in flight, a run of 1 parallel episodes has 0"),
     ("started beyond the episodes", "it has started 3001 episodes")],
)
def test_the_reference_loop_checkpoint_is_checked_too(kind, message, reference, tmp_path):
    damage, _ = DAMAGES[kind]
    a = _arrays(reference.checkpoint, tmp_path)
    damage(a)
    out = reference.place(tmp_path, deterministic_npz(a))
    with pytest.raises(PolicyFileError, match=message):
        train_policy(reference.target, reference.config, out, resume=True)
    assert out.read_bytes() == reference.policy


@pytest.mark.parametrize("cut", [0, 200, -1])
def test_a_truncated_checkpoint_file_is_refused(cut, batched, tmp_path):
    out = batched.place(tmp_path, batched.checkpoint[:cut])
    with pytest.raises(PolicyFileError, match=r"^checkpoint '.*' is damaged or not an lvibra npz file"):
        train_policy(batched.target, batched.config, out, resume=True)
    assert out.read_bytes() == batched.policy


def test_the_valid_mask_of_a_time_mdp_is_checked(panda_model, tmp_path):
    from lvibra.learning.tabular.checkpoint import save_checkpoint
    from lvibra.learning.tabular.config import QConfig
    from lvibra.learning.tabular.qlearning import train
    from lvibra.learning.tabular.train import target_for

    target = target_for(load_cell("panda"), panda_model, "time")
    config = QConfig(episodes=500, envs=16, seed=1)
    state = train(target.mdp, QConfig(episodes=500, envs=16, seed=1))
    path = tmp_path / "p.npz.checkpoint.npz"
    invalid = np.argwhere(~target.mdp.valid)[0]
    state.q[tuple(invalid)] = 0.0  # a value where the action can do nothing
    save_checkpoint(path, target.identity, config, state)
    with pytest.raises(PolicyFileError, match=r"is damaged: q is not -inf on every invalid action; delete it"):
        load_checkpoint(path, target.identity, config, target.mdp)


@pytest.fixture(scope="module")
def warm_cache():
    """The cell's cache entry, built before the cases (building it replaces older entries)."""
    build_motion_model(load_cell("panda"))


@pytest.mark.parametrize("kind", DAMAGES)
def test_the_cli_refuses_a_damaged_checkpoint_with_one_line(kind, batched, tmp_path, capsys, warm_cache):
    # Part of the hostile-input corpus (tests.hostile): in this process, so every kind is cheap.
    damage, _ = DAMAGES[kind]
    a = _arrays(batched.checkpoint, tmp_path)
    damage(a)
    out = batched.place(tmp_path, deterministic_npz(a))
    (tmp_path / "original.npz").unlink()
    line = assert_refused(kind, [*CLI_ARGS, "-o", str(out), "--resume"], tmp_path, capsys)
    assert line.startswith(f"lvibra: error: checkpoint {checkpoint_path(out)} ")


# --- privacy: one run per output ------------------------------------------------------------


def test_a_second_run_on_the_same_output_stops_before_touching_its_files(batched, tmp_path):
    out = batched.place(tmp_path, batched.checkpoint)
    holding, done = threading.Event(), threading.Event()

    def first_run() -> None:  # another thread is another run, as another process would be
        with output_lock(out):
            holding.set()
            done.wait(60)

    first = threading.Thread(target=first_run)
    first.start()
    try:
        assert holding.wait(60) and lock_path(out).exists()
        for resume in (False, True):
            with pytest.raises(OutputInUseError, match=r"^another training run is writing .*p\.npz and its checkpoint "
                               r"\(it holds the lock .*p\.npz\.lock\); wait for it to end"):
                train_policy(batched.target, batched.config, out, resume=resume)
            assert out.read_bytes() == batched.policy and checkpoint_path(out).read_bytes() == batched.checkpoint
        assert lock_path(out).exists()
    finally:
        done.set()
        first.join()
    assert not lock_path(out).exists()  # the first run ends: its lock goes
    with output_lock(out):  # the same thread may take it again around the run (as the CLI does)
        train_policy(batched.target, batched.config, out, resume=True)
        assert lock_path(out).exists()
    assert out.read_bytes() == batched.whole and not lock_path(out).exists()


@pytest.mark.slow
def test_a_lock_left_by_a_killed_run_blocks_no_one(batched, tmp_path):
    out = batched.place(tmp_path, batched.checkpoint)
    hold = ("import fcntl, os, sys, time\n"
            "fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\nfcntl.flock(fd, fcntl.LOCK_EX)\n"
            "print('locked', flush=True)\ntime.sleep(120)")
    holder = subprocess.Popen([sys.executable, "-c", hold, str(lock_path(out))], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "locked\n"
        busy = run(*CLI_ARGS, "-o", out.name, "--resume", cwd=tmp_path)
        assert busy.returncode == 2
        lines = busy.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("lvibra: error: another training run is writing p.npz"), busy.stderr
        assert out.read_bytes() == batched.policy and checkpoint_path(out).read_bytes() == batched.checkpoint
        # The command stops before any work: a cold cache stays empty (no motion model built).
        cold = tmp_path / "cold-cache"
        busy = launched("train", "-o", str(out), env={"LVIBRA_CACHE_DIR": str(cold)})
        assert busy.returncode == 2 and "another training run is writing" in busy.stderr
        assert not cold.exists() or not any(cold.iterdir())
    finally:
        holder.kill()  # as kill -9 would: the lock file stays, its lock goes with the process
        holder.wait()
    assert lock_path(out).exists()
    resumed = run(*CLI_ARGS, "-o", out.name, "--resume", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert out.read_bytes() == batched.whole
    assert not lock_path(out).exists() and not checkpoint_path(out).exists()
