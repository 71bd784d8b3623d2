"""Several Pandas on one table (panda2, panda3; 3x2): each cell's exact makespan against one arm
alone, greedy and VIBRA's fixed order against exact, how long the exact search takes, and three
arms' exact makespan against two arms' on the same seeded random start tables (the peer in the
same run).

    python bench/arms.py [--cells panda2,panda3] [--tables 100] [--seed 0] [--rows 3 --cols 2]
                         [--wide 0] [--dense 0] [--all]

Tables: every cell drawn uniformly from *, P, T, PT; tables without a piece are drawn again.
``--wide N`` times the exact search on N more such tables (seed + 1) and ``--dense N`` on N
tables with a piece in every cell, each P or PT (seed + 2), the hardest for it; on those the
baselines are only counted as finished or not. Planning times are wall-clock [s] and, beside
them, this process's CPU time [s] (less sensitive to other load on the machine). ``--all``
plans every table of the grid with a piece with exact on the last cell (4 032 on 3x2) and
prints the slowest.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.solvers.team_plan import plan_team
from lvibra.task.build import build_team
from lvibra.task.game import Team
from lvibra.task.play import Plan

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


def _plan_all(team: Team, tables: list[TableState]) -> tuple[list[dict[str, Plan]], dict[str, list[float]], list[float]]:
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


def _cell(name: str, args: argparse.Namespace) -> dict[str, list[Plan]]:
    """Print one cell's figures; return its exact plans of the seeded tables (and of --all)."""
    t0 = time.perf_counter()
    team = build_team(load_shared_cell(name, args.rows, args.cols))
    built = time.perf_counter() - t0
    shares = ", ".join(f"{'-'.join(p.arms)} {p.table.mean():.1%}" for p in team.pairs)
    print(f"\n{name} {args.rows}x{args.cols}: {team.n_arms} arms, {team.activities.n} activities per arm; activity pairs "
          f"that conflict: {shares}; built or read in {built:.1f} s")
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
    print(f"{args.tables} seeded tables (seed {args.seed}); makespans as ratios to {name}'s exact makespan:")
    print(_line("one arm alone (its optimum) / exact", ratio["one-arm"]))
    print(_line("greedy / exact", ratio["greedy"]))
    print(_line("fixed (VIBRA order) / exact", ratio["fixed"]))
    print(_line(f"exact {team.n_arms} arms / exact one arm", [1 / r for r in ratio["one-arm"]]))
    print(f"exact beaten on {beaten} tables (must be 0); exact unfinished on {sum(not r['exact'].done for r in plans)}; "
          "others unfinished: " + ", ".join(f"{s} {n}" for s, n in unfinished.items()))
    for solver, values in seconds.items():
        print(f"{solver:<8} planning time [s]: mean {statistics.mean(values):7.3f}  worst {max(values):7.3f}  "
              f"({statistics.mean(values) / statistics.mean(seconds['greedy']):7.1f} x greedy's mean)")
    print(f"exact planning CPU time [s]: mean {statistics.mean(cpu):7.3f}  worst {max(cpu):7.3f}")
    extra = [("more random tables (seed + 1)", _tables(np.random.default_rng(args.seed + 1), args.wide, args.rows, args.cols)),
             ("tables of P and PT only (seed + 2)", _dense(np.random.default_rng(args.seed + 2), args.dense, args.rows, args.cols))]
    for label, tables in extra:
        if not tables:
            continue
        more, seconds, cpu = _plan_all(team, tables)
        print(_exact_times(label, seconds["exact"], cpu))
        beaten = sum(row[s].done and row[s].total_s < row["exact"].total_s - 1e-9 for row in more for s in ratio)
        print(f"  exact beaten on {beaten} (must be 0); unfinished: "
              + ", ".join(f"{s} {sum(not row[s].done for row in more)}" for s in ratio))
    return {"exact": [row["exact"] for row in plans]}


def _every_table(name: str, rows: int, cols: int) -> None:
    team = build_team(load_shared_cell(name, rows, cols))
    tables = [TableState(rows, cols, tuple(Content(d) for d in digits))
              for digits in itertools.product(range(4), repeat=rows * cols) if any(IS_PIECE[d] for d in digits)]
    wall, cpu, unfinished, slowest = [], [], 0, ("", 0.0)
    for table in tables:
        t, c = time.perf_counter(), time.process_time()
        plan = plan_team(team, table, "exact")
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        unfinished += not plan.done
        if wall[-1] > slowest[1]:
            slowest = (str(table), wall[-1])
    print(f"\n{name} {rows}x{cols}, exact on every one of its {len(tables)} tables with a piece: wall mean "
          f"{statistics.mean(wall):.3f} s, worst {max(wall):.3f} s ([{slowest[0]}]), over 60 s on "
          f"{sum(w > 60 for w in wall)}; CPU worst {max(cpu):.3f} s; unfinished {unfinished}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", default="panda2,panda3", help="cells with several arms, comma-separated")
    parser.add_argument("--tables", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rows", type=int, default=3)
    parser.add_argument("--cols", type=int, default=2)
    parser.add_argument("--wide", type=int, default=0, help="more random tables to time exact on")
    parser.add_argument("--dense", type=int, default=0, help="tables of P and PT only to time exact on")
    parser.add_argument("--all", action="store_true", help="exact on every table of the last cell")
    args = parser.parse_args()
    cells = args.cells.split(",")
    exact = {name: _cell(name, args)["exact"] for name in cells}
    for a, b in itertools.combinations(cells, 2):
        pairs = [(p.total_s, q.total_s) for p, q in zip(exact[a], exact[b], strict=True) if p.done and q.done]
        if pairs:
            print(f"\n{b} / {a}, exact makespans on the same {len(pairs)} tables:")
            print(_line(f"exact {b} / exact {a}", [q / p for p, q in pairs]))
    if args.all:
        _every_table(cells[-1], args.rows, args.cols)


if __name__ == "__main__":
    main()
