"""The exact search of two arms within a time limit (``plan --solver exact --time-limit S``):
on 3x3, where the exact A* finishes, its makespan and bound against exact's (the peer in the same
run); on 4x4 (``panda2_dense``), where it does not, the best plan it finds against its own
proven bound and greedy's play against that best.

    python bench/team_anytime.py [--tables 20] [--seed 0] [--time-limit 10] [--dense-tables 10]
                                 [--dense-time-limit 30]

Tables: every cell drawn uniformly from *, P, T, PT; tables without a piece are drawn again
(as ``bench/arms.py`` draws them). Times are wall-clock [s]; makespans are ratios, so they hold
on a loaded machine, but what a time limit finds depends on the machine's speed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from arms import _tables  # the seeded tables bench/arms.py draws (this folder is on the path of a script in it)

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import TableState
from lvibra.learning.solvers.team_anytime import anytime
from lvibra.learning.solvers.team_plan import exact, greedy
from lvibra.task.build import build_team
from lvibra.task.play import run


def _line(name: str, values: list[float], unit: str = "") -> str:
    return f"{name:<40} mean {statistics.mean(values):7.3f}{unit}  worst {max(values):7.3f}{unit}"


def _against_exact(tables: list[TableState], limit: float) -> None:
    start = time.perf_counter()
    team = build_team(load_shared_cell("panda2", 3, 3))
    print(f"panda2 3x3 (built or read in {time.perf_counter() - start:.1f} s), {len(tables)} tables, --time-limit {limit:g}:")
    found, bound, seconds, exact_s, proven = [], [], [], [], 0
    for table in tables:
        t = time.perf_counter()
        best = exact(team, table)
        exact_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        plan = anytime(team, table, limit)
        seconds.append(time.perf_counter() - t)
        assert plan.lower_bound_s is not None
        found.append(plan.total_s / best.total_s)
        bound.append(plan.lower_bound_s / best.total_s)
        proven += bool(plan.optimal)
    print(_line("makespan found / exact", found))
    print(f"{'proven bound / exact (at most 1)':<40} mean {statistics.mean(bound):7.3f}  least {min(bound):7.3f}")
    print(f"proven optimal on {proven} of {len(tables)}; search time [s]: mean {statistics.mean(seconds):.3f}, worst "
          f"{max(seconds):.3f} (exact's, the peer: mean {statistics.mean(exact_s):.3f}, worst {max(exact_s):.3f})")


def _dense(tables: list[TableState], limit: float) -> None:
    start = time.perf_counter()
    team = build_team(load_shared_cell("panda2_dense"))
    rows, cols = team.layout.rows, team.layout.cols
    print(f"\npanda2_dense {rows}x{cols} (built or read in {time.perf_counter() - start:.1f} s), {len(tables)} tables, "
          f"--time-limit {limit:g} (the plain exact A* outgrows memory here):")
    gap, greedy_over, seconds, proven, unfinished = [], [], [], 0, 0
    for table in tables:
        t = time.perf_counter()
        plan = anytime(team, table, limit)
        seconds.append(time.perf_counter() - t)
        assert plan.lower_bound_s is not None and plan.done
        gap.append(plan.total_s / plan.lower_bound_s)
        proven += bool(plan.optimal)
        rule = run(team, table, greedy, "greedy")
        if rule.done:
            greedy_over.append(rule.total_s / plan.total_s)
        else:
            unfinished += 1
    print(_line("best known / proven bound", gap))
    print(_line("greedy / best known (the peer)", greedy_over) + f"  (greedy unfinished on {unfinished})")
    print(f"proven optimal on {proven} of {len(tables)}; search time [s]: mean {statistics.mean(seconds):.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=20, help="panda2 3x3 tables against exact")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=10.0, help="the search's limit on 3x3 [s]")
    parser.add_argument("--dense-tables", type=int, default=10, help="panda2_dense 4x4 tables")
    parser.add_argument("--dense-time-limit", type=float, default=30.0, help="the search's limit on 4x4 [s]")
    args = parser.parse_args()
    if args.tables:
        _against_exact(_tables(np.random.default_rng(args.seed), args.tables, 3, 3), args.time_limit)
    if args.dense_tables:
        _dense(_tables(np.random.default_rng(args.seed + 1), args.dense_tables, 4, 4), args.dense_time_limit)


if __name__ == "__main__":
    main()
