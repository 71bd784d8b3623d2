"""Policy files: byte-identical for the same run, checked against the cell they are used on,
and usable directly as a controller."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.errors import PolicyFileError
from lvibra.io import deterministic_npz, read_npz
from lvibra.learning.identity import RunIdentity
from lvibra.learning.mdp import time_mdp
from lvibra.learning.modes import Reward
from lvibra.learning.plan import run_controller
from lvibra.learning.policy import load_policy
from lvibra.learning.solve import plan_table, policy_controller
from lvibra.learning.tabular.train import target_for, train_policy
from tests.conftest import model_for


@pytest.fixture(scope="module")
def trained(tmp_path_factory, panda_model):
    spec = load_cell("panda")
    target = target_for(spec, panda_model, "time")
    config = target.config(episodes=40_000, envs=128, seed=1)
    folder = tmp_path_factory.mktemp("policy")
    a, b = folder / "a.npz", folder / "b.npz"
    train_policy(target, config, a)
    train_policy(target, config, b)
    return spec, a, b


def test_same_seed_same_policy_file_byte_for_byte(trained):
    _, a, b = trained
    assert a.read_bytes() == b.read_bytes()
    assert not a.with_name(a.name + ".checkpoint.npz").exists()  # removed when finished


def test_policy_round_trip_and_metadata(trained):
    spec, a, _ = trained
    policy = load_policy(a)
    m = policy.meta
    assert m.identity == RunIdentity.of(spec, "time")
    assert (m.identity.cell, m.identity.rows, m.identity.cols, m.identity.reward, m.seed, m.episodes) == (
        "panda", 2, 2, Reward.TIME, 1, 40_000)
    assert m.identity.cell_digest == spec.digest()
    assert policy.learner.greedy.shape == (m.n_states,) and policy.learner.q.dtype == np.float32


def test_the_file_keeps_the_flat_metadata_keys(trained):
    _, a, _ = trained
    meta = json.loads(str(read_npz(a)["meta"]))
    assert set(meta) == {"cell", "cell_digest", "rows", "cols", "reward", "shaping", "gamma", "alpha", "seed",
                         "episodes", "envs", "lvibra_version", "n_states", "n_actions", "format"}
    assert (meta["reward"], meta["shaping"]) == ("time", "")


def test_policy_plans_the_optimum(trained, panda_model):
    spec, a, _ = trained
    table = TableState.parse("PT,T;P,*")
    learned = plan_table(spec, panda_model, table, "policy", a)
    exact = plan_table(spec, panda_model, table, "exact")
    assert learned.done and learned.total_s == pytest.approx(exact.total_s, abs=1e-9)


def test_a_loaded_policy_is_a_controller(trained, panda_model):
    spec, a, _ = trained
    policy = policy_controller(spec, panda_model, a)
    mdp = time_mdp(panda_model)
    for s in range(0, mdp.n_states, 5):
        location, table = mdp.decode(s)
        assert policy.act(location, table) == policy(location, table) == policy.greedy[s]
    table = TableState.parse("PT,T;P,PT")
    assert run_controller(panda_model, table, policy, "policy").to_dict() == \
        plan_table(spec, panda_model, table, "policy", a).to_dict()


def test_mismatched_grid_and_damaged_files_are_refused(trained, tmp_path):
    spec, a, _ = trained
    policy = load_policy(a)
    identity = RunIdentity.of(spec, "time")
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 3x3; train one for this grid or use it with rows = 2, cols = 2$"):
        policy.check(RunIdentity(identity.cell, identity.cell_digest, 3, 3, "time"))
    with pytest.raises(PolicyFileError, match=r"learned for cell 'panda' with other values"):
        policy.check(RunIdentity("panda", "0" * 64, 2, 2, "time"))
    with pytest.raises(PolicyFileError, match=r"learned with the 'time' reward, not 'paper'"):
        policy.check(RunIdentity.of(spec, "paper"))
    with pytest.raises(PolicyFileError, match=r"learned on a 2x2 grid, not 3x3"):
        policy_controller(load_cell("panda", 3, 3), model_for("panda", 3, 3), a)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(a.read_bytes()[:200])
    with pytest.raises(PolicyFileError, match=r"is damaged or not an lvibra npz file"):
        load_policy(bad)
    with pytest.raises(PolicyFileError, match=r"does not exist"):
        load_policy(tmp_path / "missing.npz")
    unknown = tmp_path / "unknown.npz"
    meta = {**policy.meta.to_dict(), "reward": "money"}
    unknown.write_bytes(deterministic_npz({"meta": np.array(json.dumps(meta)), "greedy": np.zeros(1), "q": np.zeros(1)}))
    with pytest.raises(PolicyFileError, match=r"is not an lvibra policy \(reward 'money' is unknown"):
        load_policy(unknown)


# --- malformed policy files: each a real one with one thing changed --------------------------

Change = Callable[[dict[str, Any]], None]
_DROP = object()


def _meta(**changes: Any) -> Change:
    def change(arrays: dict[str, Any]) -> None:
        meta = json.loads(str(arrays["meta"]))
        for key, value in changes.items():
            if value is _DROP:
                del meta[key]
            else:
                meta[key] = value
        arrays["meta"] = np.array(json.dumps(meta))
    return change


def _table(name: str, make: Callable[[np.ndarray], Any]) -> Change:
    def change(arrays: dict[str, Any]) -> None:
        arrays[name] = make(arrays[name])
        if arrays[name] is _DROP:
            del arrays[name]
    return change


def _set(name: str, index: Any, value: Any) -> Change:
    def make(x: np.ndarray) -> np.ndarray:
        x = x.copy()
        x[index] = value
        return x
    return _table(name, make)


def _invalid_greedy(greedy: np.ndarray) -> np.ndarray:
    greedy = greedy.copy()
    greedy[1 * 256] = 0  # a state of location 1 (the arm over c0): moveTo c0 does nothing
    return greedy


META = r"^policy file '.*bad\.npz' is not an lvibra policy \({}"
DAMAGED_POLICY = r"^policy file '.*bad\.npz' is damaged: {}.*; train the policy again$"
POLICY_DAMAGES: dict[str, tuple[Change, str]] = {
    "rows a string": (_meta(rows="2"), META.format(r"rows = '2' must be an integer in \[1, 8\]")),
    "rows a float": (_meta(rows=2.0), META.format(r"rows = 2\.0 must be an integer")),
    "rows a bool": (_meta(rows=True), META.format(r"rows = True must be an integer")),
    "rows beyond the grid": (_meta(rows=9), META.format(r"rows = 9 must be an integer in \[1, 8\]")),
    "cols zero": (_meta(cols=0), META.format(r"cols = 0 must be an integer in \[1, 8\]")),
    "reward a number": (_meta(reward=1), META.format(r"reward = 1 is not a reward")),
    "reward unknown": (_meta(reward="money"), META.format(r"reward 'money' is unknown; use one of: time, paper")),
    "shaping unknown": (_meta(reward="paper", shaping="mine"), META.format(r"shaping 'mine' is unknown")),
    "shaping a list": (_meta(shaping=[]), META.format(r"shaping = \[\] is not a shaping name")),
    "cell a number": (_meta(cell=5), META.format(r"cell = 5 is not a cell name")),
    "digest not a digest": (_meta(cell_digest="x"), META.format(r"cell_digest = 'x' is not a SHA-256 digest")),
    "n_states off": (_meta(n_states=7), META.format(r"n_states = 7 must be 1536, the states of the 2x2 grid's MDP")),
    "n_actions a string": (_meta(n_actions="6"), META.format(r"n_actions = '6' must be 6")),
    "gamma a string": (_meta(gamma="1"), META.format(r"gamma = '1' must be a number in \[0, 1\]")),
    "gamma NaN": (_meta(gamma=float("nan")), META.format(r"gamma = nan must be a number")),
    "alpha above 1": (_meta(alpha=2.0), META.format(r"alpha = 2\.0 must be a number in \[0, 1\]")),
    "alpha a huge int": (_meta(alpha=10**400), META.format(r"alpha = 10{400} must be a number in \[0, 1\]")),
    "seed negative": (_meta(seed=-1), META.format(r"seed = -1 must be an integer >= 0")),
    "episodes zero": (_meta(episodes=0), META.format(r"episodes = 0 must be an integer >= 1")),
    "envs a fraction": (_meta(envs=1.5), META.format(r"envs = 1\.5 must be an integer >= 1")),
    "version a number": (_meta(lvibra_version=1), META.format(r"lvibra_version = 1 must be a version string")),
    "format a number": (_meta(format=1), r"has format 1; expected 'lvibra-policy-1'$"),
    "format of a later lvibra": (_meta(format="lvibra-policy-2"), r"has format 'lvibra-policy-2'; expected 'lvibra-policy-1'$"),
    "an unknown key": (_meta(extra=1), META.format(r"unknown metadata extra")),
    "a missing key": (_meta(gamma=_DROP, rows=_DROP), META.format(r"no gamma, rows recorded")),
    "a missing identity key": (_meta(rows=_DROP), META.format(r"no rows recorded")),
    "meta a JSON list": (_table("meta", lambda _: np.array("[1, 2]")), META.format(r"the metadata is a JSON list, not an object")),
    "meta not JSON": (_table("meta", lambda _: np.array("{")), META.format(r"its meta is not JSON")),
    "meta a number": (_table("meta", lambda _: np.array(3.0)), META.format(r"the metadata is a JSON float")),
    # 1536 x 6 entries, 2048 of them invalid actions
    "q all NaN": (_table("q", lambda q: np.full_like(q, np.nan)), DAMAGED_POLICY.format("q holds 7168 NaN or infinite values on valid actions")),
    "q one NaN": (_set("q", (0, 0), np.nan), DAMAGED_POLICY.format("q holds 1 NaN or infinite values on valid actions")),
    "q +inf": (_set("q", (5, 1), np.inf), DAMAGED_POLICY.format("q holds 1 NaN")),
    "q finite on an invalid action": (_set("q", (0, 4), 0.0), DAMAGED_POLICY.format("q is not -inf on every invalid action")),
    "q of integers": (_table("q", lambda q: np.zeros(q.shape, dtype=np.int32)), DAMAGED_POLICY.format("greedy holds int8 and q int32, not integers and floats")),
    "q of another shape": (_table("q", lambda q: q[:, :-1]), DAMAGED_POLICY.format(r"tables of shape \(1536,\) and \(1536, 5\)")),
    "q flat": (_table("q", lambda q: q.reshape(-1)), DAMAGED_POLICY.format(r"tables of shape \(1536,\) and \(9216,\)")),
    "greedy of floats": (_table("greedy", lambda g: g.astype(float) + 0.5), DAMAGED_POLICY.format("greedy holds float64")),
    "greedy of bools": (_table("greedy", lambda g: g > 0), DAMAGED_POLICY.format("greedy holds bool")),
    "greedy out of range": (_set("greedy", 3, 6), DAMAGED_POLICY.format(r"actions outside \[0, 6\)")),
    "greedy negative": (_set("greedy", 3, -1), DAMAGED_POLICY.format(r"actions outside \[0, 6\)")),
    "greedy an invalid action": (_table("greedy", _invalid_greedy), DAMAGED_POLICY.format("greedy picks an action that does nothing")),
    "greedy short": (_table("greedy", lambda g: g[:-1]), DAMAGED_POLICY.format(r"tables of shape \(1535,\)")),
    "no greedy": (_table("greedy", lambda _: _DROP), r"is not an lvibra policy \(it has no greedy\)$"),
}


def _damaged(source: Path, folder: Path, change: Change) -> Path:
    arrays = dict(read_npz(source))
    change(arrays)
    path = folder / "bad.npz"
    path.write_bytes(deterministic_npz(arrays))
    return path


@pytest.mark.parametrize("kind", sorted(POLICY_DAMAGES))
def test_a_malformed_policy_file_is_refused_with_one_line(kind, trained, tmp_path):
    _, a, _ = trained
    change, message = POLICY_DAMAGES[kind]
    bad = _damaged(a, tmp_path, change)
    with pytest.raises(PolicyFileError, match=message) as caught:
        load_policy(bad)
    assert "\n" not in str(caught.value) and str(bad) in str(caught.value)


def test_the_cli_refuses_a_malformed_policy_with_one_line(trained, tmp_path):
    from tests.cli import lvibra as run

    _, a, _ = trained
    bad = _damaged(a, tmp_path, _meta(rows="2"))
    for args in (("plan", "--table", "P,T;*,*", "--solver", "policy", "--policy", bad.name),
                 ("simulate", "--table", "P,T;*,*", "--authority", "dynamic", "--policy", bad.name)):
        result = run(*args, cwd=tmp_path)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
        assert lines[0] == ("lvibra: error: policy file 'bad.npz' is not an lvibra policy (rows = '2' must be an "
                            "integer in [1, 8])"), lines[0]
