"""Steps and primitives: kinds, reversal, and a step's Ruckig segment planned once."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from lvibra.cell.layout import ActionKind
from lvibra.motion import ruckig_adapter
from lvibra.motion.primitive import Primitive, Step, StepKind


def test_step_kinds_reverse_and_carry():
    assert StepKind.LIFT.reversed is StepKind.DESCEND and StepKind.DESCEND.reversed is StepKind.LIFT
    assert StepKind.GRASP.reversed is StepKind.GRASP
    assert [k.carried for k in (StepKind.MOVE, StepKind.LIFT, StepKind.TRANSFER, StepKind.DESCEND)] == [
        StepKind.CARRY, StepKind.CARRY_LIFT, StepKind.CARRY_TRANSFER, StepKind.CARRY_DESCEND]
    assert Step("lift", np.zeros(2), np.ones(2), 1.0).label is StepKind.LIFT  # strings are read
    with pytest.raises(ValueError):
        Step("fly", np.zeros(2), np.ones(2), 1.0)


def test_a_primitive_reversed_runs_its_steps_backwards():
    q = [np.full(2, float(i)) for i in range(3)]
    steps = (Step(StepKind.LIFT, q[0], q[1], 0.5), Step(StepKind.TRANSFER, q[1], q[2], 0.25))
    forward = Primitive(ActionKind.MOVE, "home", "c1", "c1", steps)
    back = forward.reversed()
    assert (back.start, back.end, back.label) == ("c1", "home", "move c1->home")
    assert [s.label for s in back.steps] == [StepKind.TRANSFER, StepKind.DESCEND]
    assert np.array_equal(back.q_start, q[2]) and np.array_equal(back.q_end, q[0])
    assert back.duration == forward.duration == 0.75


@pytest.mark.slow
def test_every_step_is_planned_with_ruckig_once(monkeypatch, tmp_path):
    from lvibra.cell.spec import load_cell
    from lvibra.motion.build import build_motion_model

    built = build_motion_model(load_cell("panda"), cache=False)
    calls = []
    real = ruckig_adapter.plan_segment

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr("lvibra.motion.model.plan_segment", counting)

    def sample(model):
        return model.trajectory([model.move("home", "c2"), model.assembles[2], model.move("pack", "c1")])

    # A freshly built model carries the segments its build planned: sampling plans nothing.
    reference = sample(built)
    assert calls == []
    # One read from the cache plans each moving step once, on first use, and never again.
    build_motion_model(load_cell("panda"), cache_dir=tmp_path)
    cached = build_motion_model(load_cell("panda"), cache_dir=tmp_path)
    assert cached.from_cache
    first = sample(cached)
    moving = {id(s) for p in (cached.move("home", "c2"), cached.assembles[2], cached.move("pack", "c1"))
              for s in p.steps if not s.holds}
    assert len(calls) == len(moving) > 0
    second = sample(cached)
    assert len(calls) == len(moving)
    for traj in (first, second):
        assert np.array_equal(traj.q, reference.q) and np.array_equal(traj.qd, reference.qd)


def test_a_copied_model_plans_its_segments_again_with_the_same_result(panda_model):
    clone = pickle.loads(pickle.dumps(panda_model))
    deep = copy.deepcopy(panda_model)
    primitives = [panda_model.move("c0", "c3"), panda_model.cleans[3]]
    reference = panda_model.trajectory(primitives)
    for other in (clone, deep):
        assert all(s.segment is None for p in other.primitives() for s in p.steps)
        traj = other.trajectory([other.move("c0", "c3"), other.cleans[3]])
        assert np.array_equal(traj.q, reference.q) and np.array_equal(traj.qdd, reference.qdd)
