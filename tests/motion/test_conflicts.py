"""The conflict table of two arms: its encoding, and its soundness against an independent
distance computation (coal on the URDF geometry, not lvibra's swept capsules)."""

from __future__ import annotations

import numpy as np
import pytest

from lvibra.cell.layout import ActionKind
from lvibra.motion.conflicts import CLEARANCE, Activities
from tests.conftest import ArmDistance, team_for


@pytest.fixture(scope="module")
def team():
    return team_for(2, 2)


def test_every_activity_index_names_its_own_primitive(team):
    acts = Activities(team.layout)
    model = team.models[0]
    seen = set()
    for location in range(team.layout.n_locations):
        seen.add(acts.rest(location))
        assert acts.primitive(model, acts.rest(location)) is None
        for cell in range(team.layout.n_cells):
            index = acts.move(location, cell)
            seen.add(index)
            primitive = acts.primitive(model, index)
            if team.layout.location_of(cell) == location:
                assert index == acts.rest(location)
            else:
                assert (primitive.action, primitive.start, primitive.end) == (ActionKind.MOVE, team.layout.locations[location], f"c{cell}")
    for kind, primitives in ((ActionKind.ASSEMBLE, model.assembles), (ActionKind.ASSEMBLE_FAIL, model.assemble_fails),
                             (ActionKind.CLEAN, model.cleans)):
        for cell in range(team.layout.n_cells):
            seen.add(acts.act(kind, cell))
            assert acts.primitive(model, acts.act(kind, cell)) is primitives[cell]
    L, N = team.layout.n_locations, team.layout.n_cells
    unused = {L + team.layout.location_of(c) * N + c for c in range(N)}  # a move onto its own cell: the rest
    assert seen == set(range(acts.n)) - unused
    assert len({acts.name(i) for i in seen}) == len(seen)


def _configurations(team, arm, activity, samples):
    acts = Activities(team.layout)
    model = team.models[arm]
    primitive = acts.primitive(model, activity)
    if primitive is None:
        return [model.location_q[activity]]
    q = model.trajectory([primitive]).q
    return list(q[np.linspace(0, len(q) - 1, samples).astype(int)])


def test_pairs_found_free_keep_the_clearance_at_every_sampled_pair(team):
    # Not time-aligned: every sample of one activity against every sample of the other.
    rng = np.random.default_rng(9)
    table = team.pairs[0].table
    free = np.argwhere(~table)
    distance = ArmDistance(team)
    assert len(free) > 20
    for a, b in free[rng.choice(len(free), 12, replace=False)]:
        qa = _configurations(team, 0, a, 8)
        qb = _configurations(team, 1, b, 8)
        closest = min(distance(x, y) for x in qa for y in qb)
        assert closest >= CLEARANCE - 1e-6, (Activities(team.layout).name(a), Activities(team.layout).name(b), closest)


def test_arms_over_one_cell_conflict_and_arms_at_home_do_not(team):
    acts = Activities(team.layout)
    table = team.pairs[0].table
    for cell in range(team.layout.n_cells):
        rest = acts.rest(team.layout.location_of(cell))
        assert table[rest, rest]
        assert table[acts.act(ActionKind.CLEAN, cell), acts.act(ActionKind.CLEAN, cell)]
    home, pack = acts.rest(team.layout.home_location), acts.rest(team.layout.pack_location)
    assert not table[home, home] and not table[pack, pack] and not table[home, pack]
    # A pair flagged as conflicting that the independent check finds touching exists.
    distance = ArmDistance(team)
    c = acts.rest(team.layout.location_of(0))
    assert distance(team.models[0].location_q[c], team.models[1].location_q[c]) < CLEARANCE


def test_the_table_is_read_back_from_the_cache(team):
    from lvibra.cell.shared import load_shared_cell
    from lvibra.task.build import build_team

    again = build_team(load_shared_cell("panda2", 2, 2))
    assert again.pairs[0].from_cache and np.array_equal(again.pairs[0].table, team.pairs[0].table)
