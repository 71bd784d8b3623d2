"""What a replay shows, against the plan or the run it comes from: the table's content over
time, the arms' motion, the captions and the people; a clip; the files it is read from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, TimelineFormatError
from lvibra.learning.solve import plan_table
from lvibra.motion.trajectory import write_trajectory
from lvibra.sim.simulator import CellSimulator
from lvibra.society.authority import Authority
from lvibra.viz.replay import ARM_ROW, read_replay, replay_of_plan, replay_of_sim
from tests.conftest import model_for

START = "PT,T;P,*"


@pytest.fixture(scope="module")
def panda():
    return load_cell("panda"), model_for("panda", 2, 2)


@pytest.fixture(scope="module")
def run(panda):
    spec, model = panda
    start = TableState.parse(START)
    return spec, start, CellSimulator(spec, model).run(start, Authority.FIXED, None, 12.0, 2, 60.0)


def test_a_plan_replay_changes_the_table_as_the_plan_does_and_lasts_as_long(panda):
    spec, model = panda
    plan = plan_table(spec, model, TableState.parse(START), "exact")
    replay = replay_of_plan(spec, model, plan)
    changed = [table for _, table in replay.tables]
    distinct = [plan.start]
    for step in plan.steps:
        if step.table_after != distinct[-1]:
            distinct.append(step.table_after)
    assert changed == distinct and len(distinct) == 4  # clean c0, then each assemble, in the plan's order
    assert replay.duration == pytest.approx(plan.total_s, abs=1e-9)
    assert replay.rows == (ARM_ROW,)
    # A piece leaves the table when its grasp ends, not when its assemble does.
    grasp = next(s for s in plan.trajectory(model).segments if s.label == "assemble c0: grasp")
    assert replay.table_at(grasp.t1 - 1e-3).cells[0] != replay.table_at(grasp.t1 + 1e-3).cells[0]
    assert replay.captions_at(grasp.t0 + 1e-3) == {ARM_ROW: "assemble c0: grasp"}


def test_a_run_replays_the_same_from_memory_and_from_its_timeline_file(run, tmp_path):
    _, start, result = run
    path = tmp_path / "timeline.json"
    result.timeline.write_json(path)
    live, back = replay_of_sim(result, start), read_replay(path)
    assert back.cells[0].name == "panda" and back.rows == live.rows
    assert [(t, str(s)) for t, s in back.tables] == [(t, str(s)) for t, s in live.tables]
    assert back.captions == live.captions
    assert np.array_equal(back.arms[0].q, live.arms[0].q) and np.array_equal(back.arms[0].t, live.arms[0].t)
    assert [h.t for h in back.humans] == [h.t for h in live.humans]
    # The arm track is the executed trajectory at the control tick, to the JSON's 1e-9 rad.
    executed = result.trajectory()
    track = live.arms[0]
    rows = np.searchsorted(executed.t, track.t - 1e-9)
    assert np.allclose(executed.q[rows], track.q, rtol=0, atol=1e-9)
    assert track.t[-1] == pytest.approx(executed.t[-1])
    # What the agents did: every action of the run is a caption of its agent.
    for action in result.actions:
        mid = (action["t0"] + action["t1"]) / 2
        assert live.captions_at(mid)[action["agent"]].startswith(f"{action['action'].split('_')[0]}")
    assert any(text.startswith("stops the arm") for text in (c.text for c in live.captions if c.row == "collision"))
    assert live.rows == ("collision", "cleaning", "assembly", "people")
    said = {c.text.split(" ")[1] for c in live.captions if c.row == "people"}
    assert live.humans and said == {str(h.id) for h in live.humans if h.t[0] < live.duration}


@pytest.mark.slow
def test_a_runs_trajectory_file_changes_the_table_where_its_jobs_end_in_any_format(run, tmp_path):
    _, _, result = run
    executed = result.trajectory()
    brake = next(s for s in executed.segments if s.label == "brake: clean c0")  # a person came: braked, held
    ends = [s.t1 for s in executed.segments if s.label == "hold: clean c0"]  # the clean ends with its hold
    tables = {}
    for suffix in (".json", ".csv", ".mcap"):
        path = tmp_path / f"run{suffix}"
        write_trajectory(path, executed)
        tables[suffix] = [(round(t, 6), str(table)) for t, table in read_replay(path, table=START).tables]
    assert tables[".json"] == tables[".csv"] == tables[".mcap"]
    cleaned = next(t for t, table in tables[".json"] if table.startswith("P,"))
    assert cleaned == round(ends[-1], 6) and cleaned > brake.t1  # at the clean's end, not at its brake
    # VIBRA's fixed order: clean c0, clean the trash at c1, then pack c0 and c2.
    assert [table for _, table in tables[".json"]] == ["PT,T;P,*", "P,T;P,*", "P,*;P,*", "*,*;P,*", "*,*;*,*"]


def test_a_clip_starts_at_zero_from_the_state_at_its_start(run):
    _, start, result = run
    replay = replay_of_sim(result, start)
    t0, t1 = 2.0, 4.5
    clip = replay.clip(t0, t1)
    assert clip.duration == pytest.approx(t1 - t0, abs=0.011)
    assert clip.offset == t0 and clip.clip(0.5, 1.0).offset == t0 + 0.5  # the time shown is the run's
    assert str(clip.table_at(0.0)) == str(replay.table_at(t0))
    assert clip.captions_at(0.5) == replay.captions_at(t0 + 0.5)
    a, b = clip.arms[0], replay.arms[0]
    k = int(np.searchsorted(b.t, t0 + 1.0))
    assert np.array_equal(a.q[np.searchsorted(a.t, b.t[k] - t0 - 1e-9)], b.q[k])
    person = clip.humans[0]
    assert person.t[0] >= 0 and person.t[-1] <= t1 - t0 + 1e-9
    with pytest.raises(LvibraError, match=r"give 0 <= start < end"):
        replay.clip(4.0, 3.0)


@pytest.mark.slow
def test_files_that_cannot_be_replayed_say_what_would_be_right(run, panda, tmp_path):
    spec, model = panda
    trajectory = plan_table(spec, model, TableState.parse(START), "exact").trajectory(model)
    path = tmp_path / "plan.json"
    write_trajectory(path, trajectory)
    with pytest.raises(LvibraError, match=r"plan.json is a trajectory: give its start table with --table"):
        read_replay(path)
    assert len(read_replay(path, table=START).tables) == 4
    with pytest.raises(LvibraError, match=r"the trajectory's joints \(panda_joint1.*\) are not those of cell 'ur5'"):
        read_replay(path, cell="ur5", table=START)
    moved = tmp_path / "moved.json"
    data = run[2].timeline.to_dict()
    assert data["cell"] == {"cell": "panda", "rows": 2, "cols": 2, "digest": spec.digest()}
    data["cell"]["digest"] = "0" * 64  # as if the cell file changed since the run
    moved.write_text(json.dumps(data))
    with pytest.raises(TimelineFormatError, match=r"cell 'panda' is not the one of the run in moved.json"):
        read_replay(moved)
    assert read_replay(moved, cell="panda").cells[0].name == "panda"  # drawn on the cell the user names
    old = tmp_path / "old.json"
    data = run[2].timeline.to_dict()
    data.pop("arms")
    old.write_text(json.dumps(data))
    with pytest.raises(TimelineFormatError, match=r"has 0 arm track\(s\) but the cell has 1 arm"):
        read_replay(old)
    broken = tmp_path / "broken.json"
    broken.write_text('{"events": [{"t": "soon"}], "humans": []}')
    with pytest.raises(TimelineFormatError, match=r"not an lvibra timeline"):
        read_replay(broken)
    events = [e for e in data["events"] if e["kind"] == "world_update"]
    events[1].pop("table")
    data["arms"] = run[2].timeline.to_dict()["arms"]
    broken.write_text(json.dumps(data))
    with pytest.raises(TimelineFormatError, match=r"timeline event \d+ \(world_update at [\d.]+ s\): no 'table'"):
        read_replay(broken)
    data["arms"][0]["t"] = data["arms"][0]["t"][::-1]
    broken.write_text(json.dumps(data))
    with pytest.raises(TimelineFormatError, match=r"arms\[''\]\.t times are not finite and in time order"):
        read_replay(broken)
