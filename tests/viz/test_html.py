"""The replay page: one self-contained HTML file whose embedded recording (decoded here
without lvibra) holds the robot's visual meshes placed by Pinocchio's forward kinematics, the
fixtures, the parts as the table changes, the people, and the captions; the same replay gives
the same bytes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lvibra.cell.fixtures import part_boxes, table_box
from lvibra.cell.spec import load_cell
from lvibra.cell.table import Content, TableState
from lvibra.kinematics.robot import Robot
from lvibra.sim.simulator import CellSimulator
from lvibra.society.authority import Authority
from lvibra.viz.html import FPS, frame_times, replay_html
from lvibra.viz.replay import replay_of_sim
from tests.conftest import model_for
from tests.viz.recording import recording, state_at, timed

START = "PT,T;P,*"


@pytest.fixture(scope="module")
def page():
    spec = load_cell("panda")
    start = TableState.parse(START)
    result = CellSimulator(spec, model_for("panda", 2, 2)).run(start, Authority.FIXED, None, 12.0, 2, 60.0)
    replay = replay_of_sim(result, start).clip(6.5, 9.5)  # a person in the cell, the arm restarting
    return spec, replay, replay_html(replay)


@pytest.mark.slow
def test_the_page_is_self_contained_and_the_same_replay_gives_the_same_bytes(page):
    _, replay, html = page
    assert html.startswith("<!doctype html>") and "__VISER_EMBED_DATA__" in html
    assert "http://" not in html.split("__VISER_EMBED_DATA__")[1][:200]
    for needle in ('src="http', "src='http", 'href="http'):
        assert needle not in html, f"the page loads {needle}...: it must work offline"
    assert replay_html(replay) == html


@pytest.mark.slow
def test_the_robot_is_drawn_where_forward_kinematics_puts_it(page):
    spec, replay, html = page
    doc = recording(html)
    times = frame_times(replay.duration)
    assert times[-1] == replay.duration and times[:2] == [0.0, 1 / FPS]  # the last state is drawn too
    assert doc["durationSeconds"] == pytest.approx(replay.duration + 1 / FPS)
    robot = Robot(spec)
    visual = robot.visual_model()
    data, geometry = robot.model.createData(), pin.GeometryData(visual)
    arm = replay.arms[0]
    created = {m["name"] for _, m in doc["messages"] if m["type"] in ("GlbMessage", "MeshMessage")}
    for t in (0.0, 1.0, 2.5):
        q = arm.q[max(int(np.searchsorted(arm.t, t + 1e-9, side="right")) - 1, 0)]
        pin.forwardKinematics(robot.model, data, q)
        pin.updateGeometryPlacements(robot.model, data, visual, geometry)
        for g, placement in zip(visual.geometryObjects, geometry.oMg):
            node = f"/robots/arm/visual/{g.name}"
            assert node in created
            # viser sends a position only where it changes; a node never moved stands at the origin.
            drawn = state_at(doc, "SetPositionMessage", node, "position", t) or (0.0, 0.0, 0.0)
            assert np.allclose(drawn, placement.translation, atol=1e-6), (g.name, t)
    moved = [np.linalg.norm(np.subtract(state_at(doc, "SetPositionMessage", "/robots/arm/visual/panda_hand_0",
                                                 "position", t), state_at(doc, "SetPositionMessage",
                                                                           "/robots/arm/visual/panda_hand_0",
                                                                           "position", 0.0)))
             for t in (2.9,)]
    assert moved[0] > 0.05  # the hand travels in these seconds


def test_fixtures_parts_people_and_captions_follow_the_replay(page):
    spec, replay, html = page
    doc = recording(html)
    boxes = {m["name"]: m["props"] for _, m in doc["messages"] if m["type"] == "BoxMessage"}
    table = table_box(spec)
    assert np.allclose(boxes["/fixtures/table"]["dimensions"], table.size)
    for i, part in enumerate(part_boxes(spec)):
        assert np.allclose(boxes[f"/parts/c{i}/piece"]["dimensions"], part.size)
    for t in np.arange(0.0, replay.duration, 0.25):
        cells = replay.table_at(t).cells
        for i, content in enumerate(cells):
            shown = state_at(doc, "SetSceneNodeVisibilityMessage", f"/parts/c{i}/piece", "visible", t)
            assert shown is (content in (Content.PIECE, Content.PIECE_TRASH)), (t, i, content)
    person = replay.humans[0]
    name = f"/people/{person.id}/hand"
    assert state_at(doc, "SetSceneNodeVisibilityMessage", name, "visible", person.t[0] + 0.05) is True
    t = round(person.t[len(person.t) // 2] * FPS) / FPS  # a frame while the person walks
    k = int(np.searchsorted(person.t, t + 1e-9, side="right")) - 1
    _, a, b = person.capsules["hand"]
    drawn = state_at(doc, "SetPositionMessage", name, "position", t)
    assert np.allclose(drawn, (np.array(a[k]) + np.array(b[k])) / 2, atol=1e-6)
    texts = [m["text"] for _, m in doc["messages"] if m["type"] == "SceneNodeUpdateMessage" and "text" in m.get("updates", {})
             for m in [{"text": m["updates"]["text"]}]]
    assert any(text.startswith("collision: stops the arm") for text in texts)
    assert any(text.startswith(f"people: person {person.id} ") for text in texts)
    assert timed(doc, "LabelMessage", "/captions/00")
