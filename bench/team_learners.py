"""Two Pandas on one table (panda2, 2x2): the independent and the central learner, trained with
the same seed and episode budget, against the exact two-arm makespan (A*, the peer) on every
2x2 table with a piece, and how long training takes against the exact search.

    python bench/team_learners.py [--episodes 50000] [--seed 0]

Each learner's greedy play (``run(team, table, learner, "policy")``) is compared with
``exact`` table by table: the ratio of the makespans, and the tables where they agree within
1 ms. "Both busy" is the share of the exact plans' summed makespans during which both arms run
a motion (move, clean or assemble) at once.
"""

from __future__ import annotations

import argparse
import statistics
import time

from lvibra.cell.shared import load_shared_cell
from lvibra.learning.solvers.team_plan import exact
from lvibra.learning.team_learn import train
from lvibra.learning.team_learner import DEFAULT_EPISODES, LearnerKind, TeamConfig, piece_tables
from lvibra.task.build import build_team
from lvibra.task.play import Plan, run

MATCH_S = 1e-3
"""Two makespans agree when they differ by at most this [s]."""


def _both_busy_s(plan: Plan) -> float:
    """Seconds of ``plan`` during which both arms run a motion."""
    spans = [[(a.t0, a.t1) for a in plan.steps if a.arm == arm and a.action != "wait"]
             for arm in dict.fromkeys(a.arm for a in plan.steps)]
    if len(spans) < 2:
        return 0.0
    return sum(max(0.0, min(b1, d1) - max(b0, d0)) for b0, b1 in spans[0] for d0, d1 in spans[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    team = build_team(load_shared_cell("panda2", 2, 2))
    tables = piece_tables(2, 2)
    print(f"panda2 2x2: {team.activities.n} activities per arm, {team.pairs[0].table.mean():.1%} of activity pairs "
          f"conflict; {len(tables)} tables with a piece")
    t = time.perf_counter()
    best = [exact(team, table) for table in tables]
    exact_s = time.perf_counter() - t
    span = sum(p.total_s for p in best)
    print(f"exact (A*, the peer): {exact_s:.2f} s for all {len(tables)} tables ({exact_s / len(tables) * 1e3:.1f} ms "
          f"per table); mean makespan {span / len(tables):.3f} s; both arms busy in "
          f"{sum(map(_both_busy_s, best)) / span:.1%} of the exact plans' time")
    print(f"{args.episodes:,} training episodes each, seed {args.seed}; greedy play on every table: makespan ratio "
          f"learned / exact, tables matching exact within {MATCH_S * 1e3:g} ms, training time and its multiple of "
          "the exact search's time:")
    print(f"{'learner':<12} {'train [s]':>9} {'x exact':>8} {'mean':>7} {'worst':>7} {'= exact':>8} {'unfinished':>10}")
    for kind in LearnerKind:
        t = time.perf_counter()
        learner = train(team, kind, TeamConfig(args.episodes, seed=args.seed))
        train_s = time.perf_counter() - t
        plans = [run(team, table, learner, "policy") for table in tables]
        ratios = [p.total_s / e.total_s for p, e in zip(plans, best) if p.done]
        matches = sum(p.done and abs(p.total_s - e.total_s) <= MATCH_S for p, e in zip(plans, best))
        unfinished = sum(not p.done for p in plans)
        print(f"{kind.value:<12} {train_s:9.1f} {train_s / exact_s:8.1f} {statistics.mean(ratios):7.4f} "
              f"{max(ratios):7.4f} {matches:4d}/{len(tables)} {unfinished:10d}")


if __name__ == "__main__":
    main()
