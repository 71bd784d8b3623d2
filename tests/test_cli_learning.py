"""The learning commands: train, plan, paper table1; interruption and --resume."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from tests.cli import lvibra as run


def test_plan_json_and_export(tmp_path):
    out = tmp_path / "plan.csv"
    result = run("plan", "--table", "PT,T;P,*", "--json", "--export", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data) == {"done", "total_s", "actions"} and data["done"]
    assert [a["action"] for a in data["actions"]] == ["move", "clean", "assemble", "move", "assemble"]
    assert [a["cell"] for a in data["actions"]] == ["c0", "c0", "c0", "c2", "c2"]
    assert data["total_s"] == pytest.approx(sum(a["duration_s"] for a in data["actions"]))
    rows = out.read_text().splitlines()
    assert rows[0].startswith("t,segment,q_panda_joint1")
    assert float(rows[-1].split(",")[0]) == pytest.approx(data["total_s"], abs=1e-9)


def test_fixed_cleans_trash_that_exact_leaves():
    exact = json.loads(run("plan", "--table", "P,T;*,*", "--json").stdout)
    fixed = json.loads(run("plan", "--table", "P,T;*,*", "--json", "--solver", "fixed").stdout)
    assert [a["action"] for a in exact["actions"]] == ["move", "assemble"]
    assert "clean" in [a["action"] for a in fixed["actions"]]
    assert fixed["total_s"] > exact["total_s"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("plan", "--table", "P,X;*,*"), r"cell \(0, 1\) is 'X'; allowed: \*, P, T, PT"),
        (("plan", "--table", "P,T,*;*,*,*"), r"is 2x3 but the grid is 2x2"),
        (("plan", "--table", "P,T;*,*", "--solver", "magic"), r"Invalid value for '--solver': 'magic' is not one of 'exact', 'closed-form', 'greedy', 'fixed', 'policy'"),
        (("plan", "--table", "P,T;*,*", "--solver", "policy"), r"--policy is needed by the policy solver"),
        (("plan", "--table", "P,T;*,*", "--solver", "policy", "--policy", "nope.npz"), r"policy file 'nope\.npz' does not exist"),
        (("train", "-o", "p.npz", "--reward", "money"), r"Invalid value for '--reward': 'money' is not one of 'time', 'paper'"),
        (("train", "-o", "p.npz", "--resume"), r"--resume finds no checkpoint at p\.npz\.checkpoint\.npz; train afresh without it"),
        (("train", "-o", "p.npz", "--curve", "c.jpg"), r"--curve c\.jpg: use a \.png name"),
        (("paper", "table1", "--shaping", "mine"), r"Invalid value for '--shaping': 'mine' is not one of 'text', 'table1'"),
        (("train", "-o", "p.npz", "--learner", "neural", "--sizes", "2x2,9x9"), r"--sizes '2x2,9x9': each size is ROWSxCOLS"),
        (("train", "-o", "p.npz", "--learner", "neural", "--sizes", "6x6"), r"the grid does not fit the table: grid\.rows = 6"),
        (("train", "-o", "p.npz", "--learner", "neural", "--cell", "panda2", "--sizes", "2x2,3x3"), r"--sizes 2x2,3x3: the learner of several arms learns one grid size; give one"),
        # --sizes and --rows/--cols reach every neural training (here its check of the checkpoint, or of the grid)
        (("train", "-o", "p.npz", "--learner", "neural", "--cell", "panda2", "--sizes", "1x2", "--resume"), r"--resume finds no checkpoint at p\.npz\.checkpoint\.npz"),
        (("train", "-o", "p.npz", "--learner", "neural", "--rows", "6", "--cols", "6"), r"grid\.rows = 6"),
        (("train", "-o", "p.npz", "--learner", "neural", "--sizes", "2x2", "--rows", "2"), r"--sizes and --rows/--cols both give the grid; give it once"),
        (("train", "-o", "p.npz", "--cell", "panda2", "--rows", "2", "--cols", "2", "--steps", "5"), r"--steps is for --learner neural; the central learner of cell panda2 takes --learner, --rows, --cols, --episodes and --seed"),
        (("train", "-o", "p.npz", "--learner", "neural", "--cell", "panda2", "--updates", "8"), r"--updates is for single-arm training; cell panda2 has several arms, whose neural training takes --learner, --sizes, --rows, --cols, --steps, --resume and --seed"),
        (("train", "-o", "p.npz", "--learner", "neural", "--cell", "panda2", "--resume"), r"--resume finds no checkpoint at p\.npz\.checkpoint\.npz; train afresh without it"),
        (("train", "-o", "p.npz", "--cell", "panda2", "--resume"), r"--resume: the central learner of a cell of several arms keeps no checkpoint"),
        (("train", "-o", "p.npz", "--learner", "neural", "--episodes", "5"), r"--episodes is an option of the tabular learner"),
        (("train", "-o", "p.npz", "--learner", "neural", "--net", "mlp", "--sizes", "2x2,3x3"), r"--sizes 2x2,3x3: the paper's MLP learns one grid size"),
        (("train", "-o", "p.npz", "--sizes", "2x2"), r"--sizes is for --learner neural"),
        (("train", "-o", "p.npz", "--learner", "neural", "--steps", "0"), r"--steps 0 must be an integer >= 1"),
    ],
)
def test_bad_learning_input_exits_2_with_one_line(tmp_path, args, message):
    import re

    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert re.search(message, lines[0]), lines[0]


def test_train_then_plan_with_the_policy(tmp_path):
    policy = tmp_path / "p.npz"
    curve = tmp_path / "curve.png"
    result = run("train", "--episodes", "40000", "--seed", "3", "-o", str(policy), "--curve", str(curve))
    assert result.returncode == 0, result.stderr
    assert policy.is_file() and curve.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    learned = json.loads(run("plan", "--table", "PT,T;P,PT", "--solver", "policy", "--policy", str(policy), "--json").stdout)
    exact = json.loads(run("plan", "--table", "PT,T;P,PT", "--json").stdout)
    assert learned["total_s"] == pytest.approx(exact["total_s"], abs=1e-9)
    # The society under dynamic authority with the learned policy: the optimum's time without
    # people; with people it still finishes.
    society = json.loads(run("simulate", "--table", "PT,T;P,PT", "--authority", "dynamic", "--policy", str(policy),
                             "--humans", "0", "--json").stdout)
    assert society["done"] and society["total_s"] == pytest.approx(exact["total_s"], abs=1e-9)
    crowded = json.loads(run("simulate", "--table", "PT,T;P,PT", "--authority", "dynamic", "--policy", str(policy),
                             "--humans", "30", "--seed", "2", "--json").stdout)
    assert crowded["done"] and crowded["human_events"] >= 2 and crowded["preemptions"] >= 2
    mismatch = run("plan", "--rows", "3", "--cols", "3", "--table", "P,*,*;*,*,*;*,*,*", "--solver", "policy", "--policy", str(policy))
    assert mismatch.returncode == 2 and "learned on a 2x2 grid, not 3x3" in mismatch.stderr


@pytest.mark.slow
def test_sigterm_keeps_a_checkpoint_and_resume_gives_the_same_policy(tmp_path):
    args = ["train", "--episodes", "400000", "--envs", "64", "--seed", "5"]
    whole = tmp_path / "whole.npz"
    assert run(*args, "-o", str(whole)).returncode == 0
    cut = tmp_path / "cut.npz"
    process = subprocess.Popen(
        [sys.executable, "-m", "lvibra.cli", *args, "-o", str(cut)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    checkpoint = tmp_path / "cut.npz.checkpoint.npz"
    assert process.stderr.readline().startswith("training 400,000 episodes")
    time.sleep(1.0)  # into training
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    if process.returncode == 0:
        pytest.fail("training finished before the signal; give it more episodes")
    assert process.returncode == 143, err  # 128 + SIGTERM
    assert "checkpoint saved to" in err and "--resume" in err and "Traceback" not in err
    started = int(err.split("interrupted after ")[1].split(" of ")[0])
    assert 0 < started < 400_000
    assert checkpoint.is_file() and not cut.exists()
    resumed = run(*args, "-o", str(cut), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert cut.read_bytes() == whole.read_bytes()
    assert not checkpoint.exists()


@pytest.mark.slow
def test_paper_table1_json(tmp_path):
    result = run("paper", "table1", "--json", "--episodes", "20000")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["gamma"] == pytest.approx(0.9)
    assert isinstance(data["iterations"], int)
    assert set(data["states"]) == {"P,T", "PT,T", "T,P"}
    for values in data["states"].values():
        assert set(values) == {"assemble", "clean", "move_to_first", "move_to_last"}
        for v in values.values():
            assert set(v) == {"learned", "exact", "paper"}
