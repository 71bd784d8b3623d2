"""The hostile-input corpus (:mod:`tests.hostile`): every case exits 2 with exactly one
``lvibra: error:`` line on stderr and no traceback, a cell-file case names the field it broke,
and every file that existed before (the case's own, the shipped cells, the cache) is unchanged.

The command runs in this process (:func:`lvibra.cli.entry.main`), so a case costs what its
check costs: the corpus is fast. Motion models come from the session's cache.
"""

from __future__ import annotations

import pytest

from lvibra.cell.spec import load_cell
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.motion.build import build_motion_model
from tests.hostile import Case, argument_cases, assert_refused, cell_cases, policy_damages, structural_cases

CASES: list[Case] = [*cell_cases(), *structural_cases(), *argument_cases()]


@pytest.fixture(scope="module", autouse=True)
def _warm_cache():
    """The cell's cache entry, built before the cases (building it replaces older entries)."""
    build_motion_model(load_cell("panda"))  # the cases that get past the cell use it


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_input_is_refused_in_one_line(case, tmp_path, capsys):
    assert_refused(case.name, case.setup(tmp_path), tmp_path, capsys, case.field)


@pytest.fixture(scope="module")
def real_policy(tmp_path_factory):
    spec = load_cell("panda")
    target = target_for(spec, build_motion_model(spec), "time")
    path = tmp_path_factory.mktemp("policy") / "p.npz"
    train_policy(target, target.config(episodes=3000, seed=1), path)
    return path


DAMAGES = policy_damages()


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("command", ["plan", "simulate"])
def test_damaged_policy_is_refused_in_one_line(damage, command, real_policy, tmp_path, capsys):
    policy = tmp_path / "damaged.npz"
    DAMAGES[damage](real_policy, policy)
    args = ["plan", "--solver", "policy"] if command == "plan" else ["simulate", "--authority", "dynamic"]
    message = assert_refused(damage, [*args, "--table", "P,T;*,PT", "--policy", str(policy)], tmp_path, capsys)
    assert "policy" in message


def test_the_corpus_is_large_and_every_case_has_its_own_name():
    names = [c.name for c in CASES]
    assert len(set(names)) == len(names)
    assert len(CASES) + 2 * len(DAMAGES) >= 150
