"""Two Pandas on one table (panda2, 3x3): the exact two-arm makespan against one arm alone,
greedy and VIBRA's fixed order against exact, and how long the exact search takes, over seeded
random start tables.

    python bench/two_arm.py [--tables 100] [--seed 0] [--rows 3 --cols 3] [--wide 0] [--dense 0]

Tables: every cell drawn uniformly from *, P, T, PT; tables without a piece are drawn again.
``--wide N`` times the exact search on N more such tables (seed + 1) and ``--dense N`` on N
tables with a piece in every cell, each P or PT (seed + 2), the hardest for it; on those the
baselines are only counted as finished or not. Planning times are wall-clock [s] and, beside
them, this process's CPU time [s] (less sensitive to other load on the machine).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.team_plan import plan_team
from lvibra.task.build import build_team
from lvibra.task.game import Team
from lvibra.task.play import TeamPlan

SOLVERS = ("exact", "greedy", "fixed", "one-arm")


def _tables(rng: np.random.Generator, count: int, rows: int, cols: int) -> list[TableState]:
    out: list[TableState] = []
    while len(out) < count:
        digits = rng.integers(0, 4, rows * cols)
        if any(IS_PIECE[d] for d in digits):
            out.append(TableState(rows, cols, tuple(Content(int(d)) for d in digits)))
    return out


def _dense(rng: np.random.Generator, count: int, rows: int, cols: int) -> list[TableState]:
    pieces = (Content.PIECE, Content.PIECE_TRASH)
    return [TableState(rows, cols, tuple(pieces[int(d)] for d in rng.integers(0, 2, rows * cols))) for _ in range(count)]


def _line(name: str, ratios: list[float], unit: str = "") -> str:
    return (f"{name:<34} mean {statistics.mean(ratios):6.3f}{unit}  worst {max(ratios):6.3f}{unit}  "
            f"best {min(ratios):6.3f}{unit}")


def _plan_all(team: Team, tables: list[TableState]) -> tuple[list[dict[str, TeamPlan]], dict[str, list[float]], list[float]]:
    """Every solver on every table: the plans, each solver's wall times [s], exact's CPU times [s]."""
    plans, seconds, cpu = [], {s: [] for s in SOLVERS}, []
    for table in tables:
        row = {}
        for solver in SOLVERS:
            t, c = time.perf_counter(), time.process_time()
            row[solver] = plan_team(team, table, solver)
            seconds[solver].append(time.perf_counter() - t)
            if solver == "exact":
                cpu.append(time.process_time() - c)
        plans.append(row)
    return plans, seconds, cpu


def _exact_times(name: str, wall: list[float], cpu: list[float]) -> str:
    over = sum(v > 10.0 for v in wall)
    return (f"exact on {len(wall)} {name}: wall mean {statistics.mean(wall):6.3f}  worst {max(wall):6.3f}  "
            f"(CPU mean {statistics.mean(cpu):6.3f}  worst {max(cpu):6.3f}); over 10 s on {over}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rows", type=int, default=3)
    parser.add_argument("--cols", type=int, default=3)
    parser.add_argument("--wide", type=int, default=0, help="more random tables to time exact on")
    parser.add_argument("--dense", type=int, default=0, help="tables of P and PT only to time exact on")
    args = parser.parse_args()
    t0 = time.perf_counter()
    team = build_team(load_shared_cell("panda2", args.rows, args.cols))
    built = time.perf_counter() - t0
    conflicts = team.pairs[0].table
    print(f"panda2 {args.rows}x{args.cols}: {conflicts.shape[0]} activities per arm, {conflicts.mean():.1%} of activity "
          f"pairs conflict; models and conflict table {'read from the cache' if team.pairs[0].from_cache else 'built'} "
          f"in {built:.1f} s")
    plans, seconds, cpu = _plan_all(team, _tables(np.random.default_rng(args.seed), args.tables, args.rows, args.cols))
    ratio: dict[str, list[float]] = {"one-arm": [], "greedy": [], "fixed": []}
    beaten, unfinished = 0, dict.fromkeys(ratio, 0)
    for row in plans:
        exact = row["exact"].total_s
        for solver in ratio:
            if row[solver].done:
                ratio[solver].append(row[solver].total_s / exact)
                beaten += row[solver].total_s < exact - 1e-9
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
    print(f"exact planning CPU time [s]: mean {statistics.mean(cpu):7.3f}  worst {max(cpu):7.3f}")
    over = sum(v > 10.0 for v in seconds["exact"])
    print(f"exact over 10 s on {over} of {args.tables} tables")
    extra = [("more random tables (seed + 1)", _tables(np.random.default_rng(args.seed + 1), args.wide, args.rows, args.cols)),
             ("tables of P and PT only (seed + 2)", _dense(np.random.default_rng(args.seed + 2), args.dense, args.rows, args.cols))]
    for name, tables in extra:
        if not tables:
            continue
        plans, seconds, cpu = _plan_all(team, tables)
        print(_exact_times(name, seconds["exact"], cpu))
        beaten = sum(row[s].done and row[s].total_s < row["exact"].total_s - 1e-9 for row in plans for s in ratio)
        print(f"  exact beaten on {beaten} (must be 0); unfinished: "
              + ", ".join(f"{s} {sum(not row[s].done for row in plans)}" for s in ratio))


if __name__ == "__main__":
    main()
