"""Every primitive's trajectory stays inside the limits and ends where its pose says."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from lvibra.errors import MotionError, TrajectoryFormatError
from lvibra.motion.ruckig_adapter import RuckigLimits, plan_brake, plan_segment
from lvibra.motion.trajectory import Trajectory, read_trajectory, trajectory_csv, write_trajectory
from tests.conftest import model_for, robot_for
from tests.limits import assert_within_limits, finite_difference_violations


@pytest.mark.parametrize(("cell", "size"), [("panda", 2), ("panda", 3), ("ur5", 2), ("xarm7", 2)])
def test_every_primitive_within_all_four_limits(cell, size):
    model = model_for(cell, size, size)
    lower, upper = model.position_limits
    for primitive in model.primitives():
        trajectory = model.trajectory([primitive])
        assert trajectory.duration == pytest.approx(primitive.duration, abs=1e-9), primitive.label
        assert_within_limits(trajectory, model.limits, lower, upper)
        assert np.all(trajectory.qd[-1] == 0) or np.allclose(trajectory.qd[-1], 0, atol=1e-9)


@pytest.mark.parametrize("cell", ["panda", "ur5", "xarm7"])
def test_every_primitive_ends_at_its_location(cell):
    model = model_for(cell, 2, 2)
    robot = robot_for(cell, 2, 2)
    for primitive in model.primitives():
        q_end = model.trajectory([primitive]).q[-1]
        xyz = model.location_xyz[model.location_index(primitive.end)]
        assert np.linalg.norm(robot.tool_pose(q_end).translation - xyz) <= 1e-3, primitive.label


def test_moves_follow_the_straight_joint_line(panda_model):
    # Phase synchronisation: the swept check of the joint line is a check of the trajectory.
    for primitive in panda_model.primitives():
        for step in primitive.steps:
            if step.dwell or np.array_equal(step.q0, step.q1):
                continue
            segment = plan_segment(step.q0, step.q1, panda_model.limits, panda_model.period)
            q, _, _ = segment.sample(panda_model.period)
            d = step.q1 - step.q0
            s = (q - step.q0) @ d / (d @ d)
            assert np.all(s >= -1e-9) and np.all(s <= 1 + 1e-9)
            assert np.max(np.abs(q - step.q0 - np.outer(s, d))) < 1e-9


def test_brake_from_moving_states_stops_within_limits(panda_model):
    rng = np.random.default_rng(3)
    limits = panda_model.limits
    tour = panda_model.trajectory(panda_model.tour()[:12])
    moving = np.flatnonzero(np.linalg.norm(tour.qd, axis=1) > 0.3)
    for k in rng.choice(moving, size=25, replace=False):
        brake = plan_brake(tour.q[k], tour.qd[k], tour.qdd[k], limits, tour.dt)
        q, qd, qdd = brake.sample(tour.dt)
        assert np.allclose(qd[-1], 0, atol=1e-9) and np.allclose(qdd[-1], 0, atol=1e-9)
        assert np.allclose(q[0], tour.q[k]) and np.allclose(qd[0], tour.qd[k])
        # Prepend the two samples before the brake so the differences see the hand-over.
        joined = np.vstack([tour.q[k - 2 : k], q])
        worst = finite_difference_violations(joined, tour.dt, limits.velocity, limits.acceleration, limits.jerk)
        assert max(worst.values()) <= 1 + 1e-5, worst
        assert brake.duration < 1.0


def test_ruckig_failures_become_motion_errors(panda_model):
    limits = panda_model.limits
    bad = RuckigLimits(-limits.velocity, limits.acceleration, limits.jerk)
    with pytest.raises(MotionError, match=r"segment: velocity limit of joint 0 is -2\.175 rad/s; it must be > 0"):
        plan_segment(np.zeros(7), np.ones(7), bad, 0.001)
    with pytest.raises(MotionError, match=r"brake: velocity limit of joint 0 is -2\.175 rad/s"):
        plan_brake(np.zeros(7), np.ones(7), np.zeros(7), bad, 0.001)
    with pytest.raises(MotionError, match=r"brake: Ruckig rejected the input"):
        plan_brake(np.zeros(7), np.full(7, np.nan), np.zeros(7), limits, 0.001)


def test_ruckig_exceptions_and_result_codes_become_one_line_motion_errors(monkeypatch):
    import ruckig

    from lvibra.motion import ruckig_adapter

    tiny = RuckigLimits(np.full(1, 1e-300), np.full(1, 1e-300), np.full(1, 1e-300))
    with pytest.raises(MotionError, match=r"^far: Ruckig rejected the input: error in step 1, dof: 0$"):
        plan_segment(np.zeros(1), np.ones(1), tiny, 0.001, what="far")

    class NoSolution:
        def __init__(self, *args):
            pass

        def calculate(self, inp, trajectory):
            return ruckig.Result.ErrorExecutionTimeCalculation

    monkeypatch.setattr(ruckig_adapter.ruckig, "Ruckig", NoSolution)
    with pytest.raises(MotionError, match=r"move: Ruckig found no trajectory \(ErrorExecutionTimeCalculation\)"):
        plan_segment(np.zeros(2), np.ones(2), RuckigLimits(np.ones(2), np.ones(2), np.ones(2)), 0.001, what="move")


def test_trajectory_json_and_csv_round_trip(tmp_path, panda_model):
    trajectory = panda_model.trajectory([panda_model.move("home", "c3"), panda_model.assembles[3]])
    path = tmp_path / "t.json"
    write_trajectory(path, trajectory)
    data = json.loads(path.read_text())
    assert set(data) == {"joint_names", "dt", "t", "q", "qd", "qdd", "segments"}
    assert data["segments"][0] == {
        "label": "move home->c3", "action": "move", "from": "home", "to": "c3",
        "t0": 0.0, "t1": pytest.approx(panda_model.move_s[0][3]),
    }
    # Segments are back to back and cover the samples.
    spans = data["segments"]
    assert all(a["t1"] == pytest.approx(b["t0"]) for a, b in itertools.pairwise(spans))
    assert spans[-1]["t1"] == pytest.approx(data["t"][-1])
    back = read_trajectory(path)
    # JSON floats are rounded to 1e-9 of their unit.
    assert np.allclose(back.q, trajectory.q, rtol=0, atol=1e-9) and back.segments == trajectory.segments
    assert np.allclose(back.qdd, trajectory.qdd, rtol=0, atol=1e-9) and back.dt == trajectory.dt
    # The CSV reads back too: every sample exactly, the spans from the labels' runs (a CSV
    # carries no action or locations, and a span without a sample of its own leaves no trace).
    csv_path = tmp_path / "t.csv"
    write_trajectory(csv_path, trajectory)
    from_csv = read_trajectory(csv_path)
    assert from_csv.joint_names == trajectory.joint_names and from_csv.dt == trajectory.dt
    for name in ("t", "q", "qd", "qdd"):
        assert np.array_equal(getattr(from_csv, name), getattr(trajectory, name)), name
    kept = [(s.label, s.t0, s.t1) for s in trajectory.segments if s.t1 > s.t0]
    assert [(s.label, s.t0, s.t1) for s in from_csv.segments] == kept
    rows = trajectory_csv(trajectory).splitlines()
    header = rows[0].split(",")
    assert header[:3] == ["t", "segment", "q_panda_joint1"] and header[-1] == "qdd_panda_joint7"
    assert len(rows) == len(trajectory.t) + 1
    assert rows[1].split(",")[1] == "move home->c3"
    assert rows[-1].split(",")[1].startswith("assemble c3")


def test_the_tool_path_rides_along_in_json_and_csv(tmp_path, panda_model, panda_robot):
    from lvibra.motion.trajectory import TOOL_COLUMNS, with_tool_path

    trajectory = with_tool_path(panda_model.trajectory([panda_model.move("home", "c3")]), panda_robot)
    assert np.array_equal(trajectory.tool[:, :3], panda_robot.tool_positions(trajectory.q))
    assert np.allclose(np.linalg.norm(trajectory.tool[:, 3:], axis=1), 1.0, rtol=0, atol=1e-12)
    path, csv_path = tmp_path / "t.json", tmp_path / "t.csv"
    write_trajectory(path, trajectory)
    write_trajectory(csv_path, trajectory)
    assert np.shape(json.loads(path.read_text())["tool_pose"]) == (len(trajectory.t), 7)
    assert np.allclose(read_trajectory(path).tool, trajectory.tool, rtol=0, atol=1e-9)
    header = csv_path.read_text().splitlines()[0].split(",")
    assert tuple(header[-7:]) == TOOL_COLUMNS == ("tool_x", "tool_y", "tool_z", "tool_qx", "tool_qy", "tool_qz", "tool_qw")
    from_csv = read_trajectory(csv_path)
    assert np.array_equal(from_csv.tool, trajectory.tool) and np.array_equal(from_csv.qdd, trajectory.qdd)
    with pytest.raises(TrajectoryFormatError, match=r"tool poses of shape \(2, 3\); expected"):
        Trajectory(("a",), 0.001, np.zeros(2), *(np.zeros((2, 1)),) * 3, (), np.zeros((2, 3)))


def test_the_gripper_events_come_from_the_grasp_and_release_spans():
    from lvibra.motion.trajectory import SegmentSpan

    def events(*spans: tuple[str, str, float, float]):
        segments = tuple(SegmentSpan(label, action, "", "", t0, t1) for label, action, t0, t1 in spans)
        return Trajectory(("a",), 0.001, np.zeros(0), *(np.zeros((0, 1)),) * 3, segments).gripper_events()

    # A plan: every step a span.
    assert events(("assemble c0: descend", "assemble", 0, 1), ("assemble c0: grasp", "assemble", 1, 1.3),
                  ("assemble c0: carry", "assemble", 1.3, 2), ("assemble c0: release", "assemble", 2, 2.2),
                  ("assemble c0: lift", "assemble", 2.2, 2.5)) == ((1, True), (2, False))
    # A failed attempt opens the empty gripper at the end of its grasp.
    assert events(("assemble_fail c1: grasp", "assemble_fail", 1, 1.3),
                  ("assemble_fail c1: lift", "assemble_fail", 1.3, 2)) == ((1, True), (1.3, False))
    # A simulation: the dwells are spans inside the action's; a hold keeps the piece.
    assert events(("assemble c1", "assemble", 0, 1), ("assemble c1: grasp", "assemble", 1, 1.3),
                  ("assemble c1", "assemble", 1.3, 2), ("hold: assemble c1", "hold", 2, 3),
                  ("assemble c1: release", "assemble", 3, 3.2), ("assemble c1", "assemble", 3.2, 4)) == \
        ((1, True), (3, False))
    # ... found no piece (the next action begins before any release), or ends with the piece held.
    assert events(("assemble c1: grasp", "assemble", 1, 1.3), ("assemble c1", "assemble", 1.3, 2),
                  ("move c1->c2", "move", 2, 3), ("assemble c2: grasp", "assemble", 3, 3.3),
                  ("assemble c2", "assemble", 3.3, 4)) == ((1, True), (1.3, False), (3, True))


def test_reading_a_bad_trajectory_file_says_what_is_expected(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"joint_names": ["a"], "dt": 0.001}')
    with pytest.raises(TrajectoryFormatError, match=r"not an lvibra trajectory: 't'; expected keys joint_names, dt, t, q"):
        read_trajectory(path)
    with pytest.raises(TrajectoryFormatError):
        Trajectory.from_dict({"joint_names": ["a"], "dt": 0.001, "t": [0, 1], "q": [[0]], "qd": [], "qdd": [], "segments": []})


def test_a_damaged_csv_gets_one_clear_error(tmp_path, panda_model):
    path = tmp_path / "t.csv"
    write_trajectory(path, panda_model.trajectory([panda_model.move("home", "c1")]))
    lines = path.read_text().splitlines()
    (tmp_path / "blank.csv").write_text("\n".join(lines[:5] + [""] + lines[5:]) + "\n\n")
    assert len(read_trajectory(tmp_path / "blank.csv").t) == len(lines) - 1
    (tmp_path / "short.csv").write_text("\n".join(lines[:3] + ["0.5,move"] + lines[3:]))
    with pytest.raises(TrajectoryFormatError, match=r"line 4 is not a sample of 23 columns"):
        read_trajectory(tmp_path / "short.csv")
    (tmp_path / "text.csv").write_text("\n".join(lines[:2] + [lines[2].replace(",", ",x", 3)]))
    with pytest.raises(TrajectoryFormatError, match=r"line 3 is not a sample"):
        read_trajectory(tmp_path / "text.csv")
    (tmp_path / "header.csv").write_text("a,b,c\n")
    with pytest.raises(TrajectoryFormatError, match="the header must be t, segment"):
        read_trajectory(tmp_path / "header.csv")


def test_trajectory_builder_joins_pieces_on_the_period_grid():
    from lvibra.motion.trajectory import TrajectoryBuilder

    builder = TrajectoryBuilder(("a", "b"), 0.001, k0=1000)
    q = np.linspace([0.0, 0.0], [1.0, 2.0], 11)
    builder.add(q, np.ones_like(q), np.zeros_like(q), "move x", "move", "home", "c0")
    builder.hold(q[-1], 5, "hold: move x", "hold", "home", "c0")
    builder.hold(q[-1], 3, "hold: move x", "hold", "home", "c0", merge=True)  # continues the span
    builder.hold(q[-1], 2, "hold: move x", "hold", "home", "c0")  # a span of its own
    t = builder.build()
    assert len(t.t) == 11 + 5 + 3 + 2 and t.t[0] == 1.0 and t.t[-1] == 1.02
    assert np.allclose(np.diff(t.t), 0.001, rtol=0, atol=1e-12)
    assert [(s.label, s.t0, s.t1) for s in t.segments] == [
        ("move x", 1.0, 1.01), ("hold: move x", 1.01, 1.018), ("hold: move x", 1.018, 1.02)]
    assert np.array_equal(t.q[10], q[-1]) and not t.qd[11:].any()
    empty = TrajectoryBuilder(("a",), 0.001).build()
    assert empty.t.shape == (0,) and empty.q.shape == (0, 1) and empty.segments == ()
