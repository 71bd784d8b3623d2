"""Two Pandas on one table (panda2, 3x3): the exact two-arm makespan against one arm alone,
greedy and VIBRA's fixed order against exact, and how long the exact search takes, over seeded
random start tables.

    python bench/two_arm.py [--tables 100] [--seed 0] [--rows 3 --cols 3]

Tables: every cell drawn uniformly from *, P, T, PT; tables without a piece are drawn again.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.game import build_team
from lvibra.learning.team_plan import plan_team


def _tables(rng: np.random.Generator, count: int, rows: int, cols: int) -> list[TableState]:
    out: list[TableState] = []
    while len(out) < count:
        digits = rng.integers(0, 4, rows * cols)
        if any(IS_PIECE[d] for d in digits):
            out.append(TableState(rows, cols, tuple(Content(int(d)) for d in digits)))
    return out


def _line(name: str, ratios: list[float], unit: str = "") -> str:
    return (f"{name:<34} mean {statistics.mean(ratios):6.3f}{unit}  worst {max(ratios):6.3f}{unit}  "
            f"best {min(ratios):6.3f}{unit}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rows", type=int, default=3)
    parser.add_argument("--cols", type=int, default=3)
    args = parser.parse_args()
    t0 = time.perf_counter()
    team = build_team(load_shared_cell("panda2", args.rows, args.cols))
    built = time.perf_counter() - t0
    conflicts = team.conflicts.table
    print(f"panda2 {args.rows}x{args.cols}: {conflicts.shape[0]} activities per arm, {conflicts.mean():.1%} of activity "
          f"pairs conflict; models and conflict table {'read from the cache' if team.conflicts.from_cache else 'built'} "
          f"in {built:.1f} s")
    ratio: dict[str, list[float]] = {"one-arm": [], "greedy": [], "fixed": []}
    seconds: dict[str, list[float]] = {s: [] for s in ("exact", "greedy", "fixed", "one-arm")}
    beaten, unfinished = 0, {s: 0 for s in ratio}
    for table in _tables(np.random.default_rng(args.seed), args.tables, args.rows, args.cols):
        plans = {}
        for solver in seconds:  # noqa: PLC0206 (seconds is filled here)
            t = time.perf_counter()
            plans[solver] = plan_team(team, table, solver)
            seconds[solver].append(time.perf_counter() - t)
        exact = plans["exact"].total_s
        for solver in ratio:  # noqa: PLC0206 (ratio and unfinished are keyed alike)
            if plans[solver].done:
                ratio[solver].append(plans[solver].total_s / exact)
                beaten += plans[solver].total_s < exact - 1e-9
            else:
                unfinished[solver] += 1
    print(f"{args.tables} seeded tables (seed {args.seed}); makespans as ratios to the exact two-arm makespan:")
    print(_line("one arm alone (its optimum) / exact", ratio["one-arm"]))
    print(_line("greedy / exact", ratio["greedy"]))
    print(_line("fixed (VIBRA order) / exact", ratio["fixed"]))
    two_over_one = [1 / r for r in ratio["one-arm"]]
    print(_line("exact two-arm / exact one-arm", two_over_one))
    print(f"exact beaten on {beaten} tables (must be 0); unfinished: "
          + ", ".join(f"{s} {n}" for s, n in unfinished.items()))
    for solver, values in seconds.items():
        print(f"{solver:<8} planning time [s]: mean {statistics.mean(values):7.3f}  worst {max(values):7.3f}  "
              f"({statistics.mean(values) / statistics.mean(seconds['greedy']):7.1f} x greedy's mean)")
    over = sum(v > 10.0 for v in seconds["exact"])
    print(f"exact over 10 s on {over} of {args.tables} tables")


if __name__ == "__main__":
    main()
