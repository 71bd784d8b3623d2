"""The human model: a smooth reach with limbs of constant length, seeded arrivals."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from lvibra.cell.grid import Grid
from lvibra.cell.spec import load_cell
from lvibra.sim.human import FOREARM, HAND, UPPER_ARM, Human, Intrusion, intrusion_schedule


@pytest.fixture()
def setting():
    spec = load_cell("panda", 3, 3)
    grid = Grid.from_spec(spec)
    return spec, Human(spec), grid.centers + np.array([0.0, 0.0, 0.08])


def test_reach_arrives_dwells_and_withdraws_smoothly(setting):
    spec, _, targets = setting
    human = Human(spec, y=targets[4][1])
    reach = Intrusion(2.0, targets[4])
    ts = np.arange(0.0, reach.t1 + 1.0, 0.001)
    hand = np.array([human.hand_position(reach, t) for t in ts])
    assert np.allclose(hand[0], human.rest) and np.allclose(hand[-1], human.rest)
    at_target = (ts >= reach.t0 + reach.reach_s) & (ts <= reach.t0 + reach.reach_s + reach.dwell_s)
    assert np.allclose(hand[at_target], targets[4])
    speed = np.linalg.norm(np.diff(hand, axis=0), axis=1) / 0.001
    assert speed.max() < 3.0 and np.all(np.linalg.norm(np.diff(speed)) < 1.0)  # no jumps


@pytest.mark.parametrize("size", [2, 3, 4])
def test_limbs_keep_their_lengths_at_every_cell(size):
    spec = load_cell("panda", size, size)
    targets = Grid.from_spec(spec).centers + np.array([0.0, 0.0, 0.08])
    for target in targets:
        seg = Human(spec, y=target[1]).segments(target)
        assert np.linalg.norm(seg["upper_arm"][1] - seg["upper_arm"][0]) == pytest.approx(UPPER_ARM)
        assert np.linalg.norm(seg["forearm"][1] - seg["forearm"][0]) == pytest.approx(FOREARM)
        assert np.linalg.norm(seg["hand"][1] - seg["hand"][0]) == pytest.approx(HAND)
        assert np.allclose(seg["hand"][1], target)
        assert seg["upper_arm"][1][2] < max(seg["upper_arm"][0][2], seg["forearm"][1][2]) + 1e-9  # elbow down


def test_capsules_are_where_the_segments_are(setting):
    spec, _, targets = setting
    seg = Human(spec, y=targets[0][1]).segments(targets[0])
    objects = Human.collision_objects(seg)
    a, b = seg["hand"]
    probe = fcl.CollisionObject(fcl.Sphere(0.001), fcl.Transform(0.5 * (a + b)))
    assert fcl.collide(objects["hand"], probe, fcl.CollisionRequest(), fcl.CollisionResult())
    far = fcl.CollisionObject(fcl.Sphere(0.001), fcl.Transform(0.5 * (a + b) + np.array([0, 0, 0.2])))
    assert not fcl.collide(objects["hand"], far, fcl.CollisionRequest(), fcl.CollisionResult())


def test_schedule_is_seeded_and_one_person_at_a_time(setting):
    spec, human, targets = setting
    a = intrusion_schedule(6.0, 300.0, targets, np.random.default_rng(4))
    b = intrusion_schedule(6.0, 300.0, targets, np.random.default_rng(4))
    assert [x.t0 for x in a] == [x.t0 for x in b] and len(a) > 10
    assert all(x.t1 <= y.t0 for x, y in zip(a, a[1:]))
    assert intrusion_schedule(0.0, 300.0, targets, np.random.default_rng(4)) == []
