"""``--export F.mcap`` and ``--tool-path`` of ``lvibra plan`` and ``lvibra simulate``, one arm
and two: the ROS 2 messages (decoded by mcap-ros2-support alone) hold what the JSON export of
the same run holds; the same run writes the same bytes; bad options exit 2 with one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.motion import ros_messages
from lvibra.motion.trajectory import read_trajectories, read_trajectory
from tests.cli import lvibra as run
from tests.motion.test_mcap_file import decoded, ns
from tests.test_cli_simulate import ARGS as SIMULATE
from tests.test_cli_team import CELL as TWO_ARMS

pytestmark = pytest.mark.slow  # planned and simulated runs written as MCAP

PLAN = ("plan", "--table", "PT,T;P,*")


def joint_trajectory(topics: dict, arm: str = "") -> tuple[list[str], list[int], np.ndarray]:
    [(_, _, message)] = topics[f"{'/' + arm if arm else ''}/joint_trajectory"]
    start = ros_messages.nanoseconds(message.header.stamp)
    times = [start + ros_messages.nanoseconds(p.time_from_start) for p in message.points]
    return list(message.joint_names), times, np.array([p.positions for p in message.points])


def test_plan_mcap_holds_what_the_json_holds_and_the_same_run_the_same_bytes(tmp_path):
    files = [tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "plan.json"]
    for path in files:
        result = run(*PLAN, "--export", str(path), "--tool-path")
        assert result.returncode == 0, result.stderr
        assert f"wrote {path}" in result.stderr
    assert files[0].read_bytes() == files[1].read_bytes()
    reference = json.loads(files[2].read_text())
    names, times, q = joint_trajectory(decoded(files[0]))
    assert names == reference["joint_names"] and times == [ns(t) for t in reference["t"]]
    assert np.allclose(q, reference["q"], rtol=0, atol=1e-9)  # the JSON is rounded to 1e-9
    back = read_trajectory(files[0])
    assert np.allclose(back.tool, reference["tool_pose"], rtol=0, atol=1e-9)
    assert [s.to_dict() for s in back.segments] == reference["segments"]


def test_simulate_mcap_has_the_gripper_events_of_the_executed_run(tmp_path):
    mcap, reference = tmp_path / "run.mcap", tmp_path / "run.json"
    for path in (mcap, reference):
        assert run(*SIMULATE, "--export", str(path)).returncode == 0
    executed = read_trajectory(reference)
    topics = decoded(mcap)
    assert "/tool_path" not in topics
    names, times, q = joint_trajectory(topics)
    assert names == list(executed.joint_names) and times == [ns(t) for t in executed.t]
    assert np.allclose(q, executed.q, rtol=0, atol=1e-9)
    gripper = [(t, m.data) for t, _, m in topics["/gripper/closed"]]
    grasps = [s.t0 for s in executed.segments if s.label.endswith(": grasp")]
    releases = [s.t0 for s in executed.segments if s.label.endswith(": release")]
    assert len(grasps) == len(releases) == 2  # both pieces packed, a person in the cell meanwhile
    assert gripper == [(0, False)] + sorted([(ns(t), True) for t in grasps] + [(ns(t), False) for t in releases])
    labels = [m.data for _, _, m in topics["/segment"]]
    assert any(label.startswith("brake: ") for label in labels) and any(label.startswith("hold: ") for label in labels)


def test_two_arm_plan_mcap_has_each_arm_on_its_own_topics(tmp_path):
    mcap, reference = tmp_path / "team.mcap", tmp_path / "team.json"
    for path in (mcap, reference):
        result = run("plan", *TWO_ARMS, "--table", "P,*;*,P", "--solver", "greedy", "--export", str(path), "--tool-path")
        assert result.returncode == 0, result.stderr
    team = json.loads(reference.read_text())
    topics = decoded(mcap)
    for arm in team["arms"]:
        names, times, q = joint_trajectory(topics, arm["name"])
        assert names == arm["joint_names"] and times == [ns(t) for t in team["t"]]
        assert np.allclose(q, arm["q"], rtol=0, atol=1e-9)
        assert len(topics[f"/{arm['name']}/tool_path"][0][2].poses) == len(team["t"])
        assert np.shape(arm["tool_pose"]) == (len(team["t"]), 7)
    assert list(read_trajectories(mcap)) == ["west", "east"]


def test_bad_export_options_exit_2_with_one_line(tmp_path):
    cases = [
        ((*PLAN, "--tool-path"), "--tool-path adds the tool's poses to the exported trajectory; give --export FILE"),
        ((*PLAN, "--export", str(tmp_path / "t.bag")), r"use a .json or .csv or .mcap name"),
        (("plan", *TWO_ARMS, "--table", "P,*;*,P", "--export", str(tmp_path / "t.csv")),
         "a trajectory of several arms is written as JSON or MCAP; use a .json or .mcap name"),
    ]
    for args, message in cases:
        result = run(*args)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and message in result.stderr, result.stderr
    assert list(tmp_path.iterdir()) == []
