"""``lvibra train`` and ``lvibra plan --solver policy`` on a two-arm cell (panda2 2x2): the
round trip, and bad input getting one line and exit status 2."""

from __future__ import annotations

import json

import pytest

from lvibra.cell.table import TableState
from lvibra.learning.solvers.team_plan import exact
from tests.cli import lvibra as run
from tests.conftest import team_for

CELL = ("--cell", "panda2", "--rows", "2", "--cols", "2")
TABLE = "P,T;PT,P"


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    """Each learner trained once through the CLI, with few episodes: (file, the run)."""
    folder = tmp_path_factory.mktemp("policies")
    out = {}
    for learner in ("central", "independent"):
        path = folder / f"{learner}.npz"
        out[learner] = path, run("train", *CELL, "--learner", learner, "-o", str(path), "--episodes", "2000")
    return out


def _in_process(capsys, *args: str) -> tuple[int, str, str]:
    """Run the CLI's entry in this process (the installed command runs in the fixture and in
    the last test): (exit status, stdout, stderr)."""
    from lvibra.cli.entry import main

    with pytest.raises(SystemExit) as exited:
        main(list(args))
    captured = capsys.readouterr()
    return int(exited.value.code or 0), captured.out, captured.err


@pytest.mark.slow
def test_train_then_plan_with_the_policy(capsys, policies):
    best = exact(team_for(2, 2), TableState.parse(TABLE, 2, 2)).total_s
    for learner, (path, trained) in policies.items():
        assert trained.returncode == 0, trained.stderr
        assert trained.stdout.startswith(f"{path}: {learner} learner, ") and "2,000 episodes (seed 0)" in trained.stdout
        assert "greedy play finishes 240 of 240 tables with a piece" in trained.stdout
        assert f"wrote {path}" in trained.stderr
        code, out, err = _in_process(capsys, "plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy", str(path))
        assert code == 0, err
        lines = out.splitlines()
        assert "solver policy, each starting at home" in lines[0] and lines[-1].startswith("done: makespan ")
        code, out, err = _in_process(capsys, "plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy",
                                     str(path), "--json")
        plan = json.loads(out)
        assert set(plan) == {"done", "total_s", "actions"} and plan["done"] and plan["total_s"] >= best - 1e-9
        assert sum(a["action"] == "assemble" for a in plan["actions"]) == 3


@pytest.mark.parametrize(("args", "message"), [
    (("train", "-o", "{out}", "--learner", "central"), "--learner is for cells of several arms; cell panda has one arm"),
    (("train", *CELL, "-o", "{out}", "--reward", "paper"), "--reward is for single-arm training; cell panda2 has several arms"),
    (("train", *CELL, "-o", "{out}", "--resume"), "--resume: the central learner of a cell of several arms keeps no checkpoint"),
    (("train", *CELL, "-o", "{out}", "--envs", "4"), "--envs is for single-arm training"),
    (("train", *CELL, "-o", "{out}", "--alpha", "0.5"), "--alpha is for single-arm training"),
    (("train", *CELL, "-o", "{out}", "--curve", "{tmp}/c.png"), "--curve is for single-arm training"),
    (("train", "--cell", "panda2", "-o", "{out}"), "--rows x cols = 3x3 is 9 cells; the tabular learners of several arms take at most 4"),
    (("train", *CELL, "-o", "{out}", "--episodes", "0"), "--episodes 0 must be an integer in [1, 10^9]"),
    (("train", *CELL, "-o", "{out}", "--learner", "joint"), "Invalid value for '--learner'"),
    (("plan", *CELL, "--table", TABLE, "--solver", "policy"), "--policy is needed by the policy solver: a policy file lvibra train wrote for this cell"),
    (("plan", *CELL, "--table", TABLE, "--policy", "{policy}"), "--policy is only used by the policy solver, not by exact"),
    (("plan", "--cell", "panda2", "--rows", "1", "--cols", "2", "--table", "P,*", "--solver", "policy", "--policy",
      "{policy}"), "the policy was learned on a 2x2 grid, not 1x2"),
    (("plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy", "{out}"), "is damaged or not an lvibra npz file"),
    (("plan", "--table", "P,*;*,P", "--solver", "policy", "--policy", "{policy}"),
     "is a two-arm policy (central learner); this cell has one arm and needs a one-arm policy"),
    (("train", *CELL, "-o", "{out}", "--learner", "neural", "--updates", "8"), "--updates is for single-arm training"),
    (("plan", *CELL, "--table", TABLE, "--search", "8"), "--search plays rollouts of a learned policy; the exact solver takes none"),
    (("plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy", "{policy}", "--search", "8"),
     "holds a central Q-table: leave --search out"),
    (("plan", "--table", "P,*;*,P", "--solver", "policy", "--policy", "{policy}", "--search", "8"),
     "--search plays rollouts of a policy of several arms (--cell panda2, panda3); on a cell of one arm leave it out"),
    (("plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy", "{policy}", "--search", "0"),
     "--search 0 is invalid: the search plays a whole number of rollouts of the policy, 1 .. 4096"),
])
def test_bad_input_exits_2_with_one_line_and_keeps_the_output(capsys, tmp_path, policies, args, message):
    out = tmp_path / "p.npz"
    out.write_text("precious")
    args = tuple(a.format(out=out, tmp=tmp_path, policy=policies["central"][0]) for a in args)
    code, _, err = _in_process(capsys, *args)
    assert code == 2, (args, err)
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert out.read_text() == "precious"


def test_a_foreign_policy_fails_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really")
    result = run("plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy", str(bad))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith("lvibra: error: policy file") and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_policy_searched_within_a_time_limit_is_never_worse_and_proves_the_minimum(capsys, policies):
    best = exact(team_for(2, 2), TableState.parse(TABLE, 2, 2)).total_s
    for path, _ in policies.values():
        code, out, err = _in_process(capsys, "plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy",
                                     str(path), "--json")
        alone = json.loads(out)["total_s"]
        code, out, err = _in_process(capsys, "plan", *CELL, "--table", TABLE, "--solver", "policy", "--policy",
                                     str(path), "--time-limit", "60", "--json")
        assert code == 0, err
        searched = json.loads(out)
        assert searched["optimal"] is True and abs(searched["total_s"] - best) <= 2e-9 <= alone - best + 2e-9
