"""The two-arm forms of the CLI (panda2 on a 2x2 grid): plan, its JSON and export, the model
export, simulate, and the inputs that do not apply to two arms."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from tests.cli import lvibra as run

CELL = ("--cell", "panda2", "--rows", "2", "--cols", "2")


@pytest.mark.slow
def test_plan_json_lists_each_arms_actions_on_one_clock(tmp_path):
    export = tmp_path / "traj.json"
    result = run("plan", *CELL, "--table", "P,T;PT,P", "--solver", "exact", "--json", "--export", str(export))
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    assert set(plan) == {"done", "total_s", "actions"} and plan["done"]
    assert {a["arm"] for a in plan["actions"]} <= {"west", "east"}
    for a in plan["actions"]:
        assert set(a) == {"arm", "action", "cell", "t0", "t1"} and 0 <= a["t0"] <= a["t1"]
    packed = [a["t1"] for a in plan["actions"] if a["action"] == "assemble"]
    assert len(packed) == 3 and max(packed) == plan["total_s"]  # P, PT and P packed
    traj = json.loads(export.read_text())
    assert set(traj) == {"dt", "t", "arms", "segments"}
    assert [a["name"] for a in traj["arms"]] == ["west", "east"]
    for arm in traj["arms"]:
        assert arm["robot_urdf"] == "panda_description/urdf/panda_collision.urdf"
        assert np.asarray(arm["q"]).shape == (len(traj["t"]), len(arm["joint_names"]))
    assert {s["arm"] for s in traj["segments"]} == {"west", "east"}


def test_plan_text_and_every_two_arm_solver(tmp_path):
    for solver in ("exact", "one-arm"):  # greedy and fixed: tests/task/test_game.py
        result = run("plan", *CELL, "--table", "P,*;*,PT", "--solver", solver)
        assert result.returncode == 0, result.stderr
        assert result.stdout.splitlines()[-1].startswith("done: makespan ")


def test_export_model_has_one_model_per_arm_and_the_conflicts(tmp_path):
    out = tmp_path / "m.json"
    result = run("cell", "export-model", *CELL, "-o", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert set(data) == {"cell", "rows", "cols", "arms", "conflicts"}
    assert [m["cell"] for m in data["arms"]] == ["panda2.west", "panda2.east"]
    [conflicts] = data["conflicts"]  # one pair
    assert conflicts["arms"] == ["west", "east"]
    assert conflicts["of"] == len(conflicts["activities"]) ** 2 and conflicts["count"] == len(conflicts["pairs"])


def test_cell_show_of_three_arms_has_each_arm_and_the_conflicts_of_every_pair(tmp_path):
    cell = ("--cell", "panda3", "--rows", "2", "--cols", "2")
    shown = run("cell", "show", *cell)
    assert shown.returncode == 0, shown.stderr
    lines = shown.stdout.splitlines()
    assert lines[0] == "cell panda3: 3 arms (west, east, south)"
    assert [line.split(":")[0] for line in lines if line.startswith("arm ")] == ["arm west", "arm east", "arm south"]
    assert sum(line.startswith("pack ") for line in lines) == 3  # each arm's bin, solved by IK
    out = tmp_path / "m.json"
    assert run("cell", "export-model", *cell, "-o", str(out)).returncode == 0
    exported = json.loads(out.read_text())["conflicts"]
    shown_pairs = [line for line in lines if line.startswith("conflicts ")]
    assert shown_pairs == [f"conflicts {' / '.join(c['arms'])}: {c['count']:,} of {c['of']:,} pairs of activities "
                           "may not run at the same time" for c in exported]
    assert len(shown_pairs) == 3


def test_two_arm_inputs_that_do_not_apply_exit_2_with_one_line(tmp_path):
    cases = [
        (("simulate", *CELL, "--table", "P,*;*,P", "--export", str(tmp_path / "t.csv")), "written as JSON"),
        (("plan", *CELL, "--table", "P,*;*,P", "--solver", "policy"), "a policy file lvibra train wrote for this cell"),
        (("plan", *CELL, "--table", "P,*;*,P", "--export", str(tmp_path / "t.csv")), "written as JSON"),
        (("plan", "--table", "P,*;*,P", "--solver", "one-arm"), "one-arm compares with several arms"),
    ]
    for args, message in cases:
        result = run(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.mark.slow
def test_simulate_two_arms_json_export_gantt_and_a_learned_policy(tmp_path):
    out = {name: tmp_path / name for name in ("x.json", "g.png", "t.json", "p.npz")}
    result = run("simulate", *CELL, "--table", "P,T;PT,P", "--humans", "12", "--seed", "1", "--json",
                 "--export", str(out["x.json"]), "--gantt", str(out["g.png"]), "--timeline", str(out["t.json"]))
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["done"] and "P" not in summary["table"]  # no piece left
    assert set(summary["packed"]) == {"west", "east"} and summary["min_arm_separation_m"] > 0.0
    assert all(a["arm"] in ("west", "east") and a["t0"] <= a["t1"] for a in summary["actions"])
    traj = json.loads(out["x.json"].read_text())
    assert set(traj) == {"dt", "t", "arms", "segments"} and traj["t"][-1] == summary["end_s"]
    assert [a["name"] for a in traj["arms"]] == ["west", "east"]
    for arm in traj["arms"]:
        assert set(arm) == {"name", "robot_urdf", "base_pose", "joint_names", "q", "qd", "qdd"}
        assert np.asarray(arm["qdd"]).shape == (len(traj["t"]), len(arm["joint_names"]))
    assert all(set(s) == {"arm", "label", "action", "from", "to", "t0", "t1"} for s in traj["segments"])
    assert out["g.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert any(e["kind"] == "human_enter" for e in json.loads(out["t.json"].read_text())["events"])
    # A learned two-arm policy plays in the society.
    assert run("train", *CELL, "--episodes", "3000", "-o", str(out["p.npz"])).returncode == 0
    played = run("simulate", *CELL, "--table", "P,T;PT,P", "--authority", "dynamic", "--policy", str(out["p.npz"]),
                 "--humans", "0")
    assert played.returncode == 0, played.stderr
    assert "playing the policy in" in played.stdout and "done (no piece left)" in played.stdout


@pytest.mark.slow
def test_plan_within_a_time_limit_gives_the_bound_and_whether_it_is_proven():
    exact = json.loads(run("plan", *CELL, "--table", "PT,T;P,P", "--json").stdout)
    result = run("plan", *CELL, "--table", "PT,T;P,P", "--time-limit", "60", "--json")
    assert result.returncode == 0, result.stderr
    bounded = json.loads(result.stdout)
    assert list(bounded) == ["done", "total_s", "lower_bound_s", "optimal", "actions"]
    assert bounded["total_s"] == exact["total_s"] == bounded["lower_bound_s"] and bounded["optimal"] is True
    text = run("plan", *CELL, "--table", "PT,T;P,P", "--time-limit", "60").stdout.splitlines()[-1]
    assert text == f"done: makespan {exact['total_s']:.3f} s (the last piece packed); proven minimal"


def test_a_time_limit_where_it_does_not_apply_exits_2_with_one_line():
    cases = [
        (("plan", "--table", "P,*;*,P", "--time-limit", "5"), "--time-limit bounds the exact search of several arms"),
        (("plan", *CELL, "--table", "P,*;*,P", "--solver", "greedy", "--time-limit", "5"),
         "the greedy solver takes none: give --solver exact"),
        (("plan", *CELL, "--table", "P,*;*,P", "--time-limit", "0"), "--time-limit 0 is invalid: .* seconds > 0"),
        (("plan", *CELL, "--table", "P,*;*,P", "--time-limit", "nan"), "--time-limit nan is invalid"),
    ]
    for args, message in cases:
        result = run(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert len(result.stderr.splitlines()) == 1 and re.search(message, result.stderr), (args, result.stderr)


def test_a_search_stopped_by_its_time_limit_gives_its_plan_and_the_gap_to_its_bound():
    # A microsecond is over at the search's first look at the clock (after 64 expansions, as
    # many on every machine), before a proof of this table's minimum (21.006 s).
    args = ("plan", *CELL, "--table", "PT,PT;PT,PT", "--time-limit", "0.000001")
    bounded = json.loads(run(*args, "--json").stdout)
    assert bounded["optimal"] is False and bounded["lower_bound_s"] <= 21.006 < bounded["total_s"]
    gap = 100 * (bounded["total_s"] / bounded["lower_bound_s"] - 1)
    assert run(*args).stdout.splitlines()[-1] == (
        f"done: makespan {bounded['total_s']:.3f} s (the last piece packed); best found within --time-limit, proven "
        f"lower bound {bounded['lower_bound_s']:.3f} s (at most {gap:.1f} % above the minimum)")
