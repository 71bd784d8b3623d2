"""Two Pandas on one table: the central neural learner (lvibra.learning.neural.team_neural) against
the exact two-arm makespan (A*, the peer), the greedy rule, the faster arm alone, and a proven
lower bound, on seeded tables.

    python bench/team_neural.py [--cell panda2] [--grid 3x3] [--steps 1000000] [--seed 0]
                                [--tables 100] [--envs 256 --updates 4 --batch 512 --n-step 8
                                --hidden 64] [--save LEARNER.npz | --load LEARNER.npz]
    python bench/team_neural.py --cell panda2_dense --grid 4x4 --steps 1500000

Trains on the grid with the given decisions and seed (or loads a learner saved by ``--save``),
then plans every table with greedy play of the learner (``task.play.run``), with the greedy
rule, with the faster arm alone (its single-arm optimum, the other arm at home: what a second
arm has to beat) and, up to 3x3, with ``exact``: on 2x2 all 240 tables with a piece, on a larger
grid ``--tables`` seeded random tables with a piece (each cell uniform over *, P, T, PT; seed
1). Beyond 3x3 the A* search is out of reach and the yardstick is the admissible bound of
``team_bound.TeamBound`` at the start state (never above the minimum makespan; its argument is
in its docstring, its checks in tests/task/test_game.py); on grids where ``exact`` runs,
exact / bound says how far below the minimum that bound lies. Printed: each plan's makespan
over the yardstick (mean and worst over the tables it finishes), the tables each finishes, the
learner against greedy table by table, the training wall time [s], and the learner's time per
decision [ms] (one ``act`` call: the state to arrays, the jitted network, the choice;
compilation apart).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.neural.team_neural import NeuralTeamLearner, game_config, train_team_neural
from lvibra.learning.solvers.team_bound import bound_for
from lvibra.learning.solvers.team_plan import RULES, exact, one_arm
from lvibra.learning.team_learner import piece_tables
from lvibra.task.build import build_team
from lvibra.task.game import Team
from lvibra.task.play import run

EXACT_CELLS = 9
"""The largest grid (in cells) the A* search is run on."""


def tables_for(rows: int, cols: int, count: int, seed: int = 1) -> list[TableState]:
    """Every table with a piece on 2x2; else ``count`` seeded random ones."""
    if rows * cols <= 4:
        return list(piece_tables(rows, cols))
    rng, out = np.random.default_rng(seed), []
    while len(out) < count:
        digits = rng.integers(0, 4, rows * cols)
        if IS_PIECE[digits].any():
            out.append(TableState(rows, cols, tuple(Content(int(d)) for d in digits)))
    return out


class TimedChooser:
    """A learner as a Chooser that times its calls [s]."""

    def __init__(self, learner: NeuralTeamLearner) -> None:
        self.learner, self.seconds = learner, []  # type: list[float]

    def __call__(self, team: Team, state, k: int, mask) -> int:  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        action = self.learner.act(team, state, k, mask)
        self.seconds.append(time.perf_counter() - t0)
        return action


def _ratios(plans, yardstick: list[float]) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.array([p.total_s / y for p, y in zip(plans, yardstick, strict=True) if p.done])


def _line(name: str, plans, yardstick: list[float], peer: str) -> str:  # type: ignore[no-untyped-def]
    r = _ratios(plans, yardstick)
    return (f"{name:<10} / {peer}: mean {r.mean():.4f} worst {r.max():.4f}; finished "
            f"{sum(p.done for p in plans)} of {len(plans)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell", default="panda2", help="a two-arm cell (panda2, panda2_dense)")
    parser.add_argument("--grid", default="3x3")
    parser.add_argument("--steps", type=int, default=1_000_000, help="training decisions, all games together")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tables", type=int, default=100, help="seeded tables on a grid larger than 2x2")
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--updates", type=int, default=4)
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--n-step", type=int, default=8)
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--save", help="write the trained learner's arrays to this npz")
    parser.add_argument("--load", help="evaluate the learner in this npz instead of training")
    args = parser.parse_args()
    rows, cols = (int(x) for x in args.grid.lower().split("x"))
    team = build_team(load_shared_cell(args.cell, rows, cols))
    print(f"{args.cell} {rows}x{cols}: {team.n_actions} actions per arm, decision limit {team.decision_limit()}")
    t0 = time.perf_counter()
    if args.load:
        with np.load(args.load) as data:
            learner = NeuralTeamLearner.from_arrays({k: data[k] for k in data.files}, len(team.names))
        print(f"loaded {args.load}: {learner.config}")
        train_s = float("nan")
    else:
        config = game_config(steps=args.steps, envs=args.envs, updates=args.updates, batch=args.batch,
                             n_step=args.n_step, hidden=args.hidden, learning_rate=args.lr, seed=args.seed)
        print(f"training {config}")

        def report(p) -> None:  # type: ignore[no-untyped-def]
            print(f"  {p.steps:>10,} decisions {time.perf_counter() - t0:7.1f} s: held-out greedy makespan "
                  f"{p.mean_s:.3f} s ({p.finished:.0%} finished); exploring training games {p.train_mean_s:.3f} s; "
                  f"locks {p.locks}", flush=True)

        learner = train_team_neural(team, config, report)
        train_s = time.perf_counter() - t0
        if args.save:
            np.savez(args.save, **learner.arrays())
    tables = tables_for(rows, cols, args.tables)
    t1 = time.perf_counter()
    bound = [bound_for(team)(team.start(t)) * team.period for t in tables]
    bound_s = time.perf_counter() - t1
    chooser = TimedChooser(learner)
    learner.act(team, team.start(tables[0]), 0, team.mask(team.start(tables[0]), 0))  # compiles the decision
    learned = [run(team, t, chooser, "policy") for t in tables]
    greedy = [run(team, t, RULES["greedy"], "greedy") for t in tables]
    alone = [one_arm(team, t) for t in tables]
    n = len(tables)
    if rows * cols <= EXACT_CELLS:
        t1 = time.perf_counter()
        best = [exact(team, t) for t in tables]
        exact_s = time.perf_counter() - t1
        assert all(b.done for b in best)
        yardstick, peer = [b.total_s for b in best], "exact"
        print(f"{n} tables; peer: exact (A*), {exact_s:.1f} s for all, mean makespan {np.mean(yardstick):.3f} s; "
              f"exact / bound: mean {np.mean(np.array(yardstick) / bound):.4f} worst "
              f"{np.max(np.array(yardstick) / bound):.4f}")
        print(f"learned equal to exact within 1 ms on "
              f"{sum(abs(p.total_s - y) <= 1e-3 for p, y in zip(learned, yardstick) if p.done)}; below exact on "
              f"{int(np.sum(_ratios(learned, yardstick) < 1 - 1e-9))} (never, if the bench is sound)")
    else:
        yardstick, peer = bound, "bound"
        print(f"{n} tables; peer: the admissible lower bound at the start ({bound_s:.1f} s for all), mean "
              f"{np.mean(bound):.3f} s; exact A* is out of reach beyond {EXACT_CELLS} cells")
    for name, plans in (("learned", learned), ("greedy", greedy), ("one arm", alone)):
        print(_line(name, plans, yardstick, peer))
    both = [(p, g) for p, g in zip(learned, greedy) if p.done and g.done]
    print(f"learned / greedy: mean {np.mean([p.total_s / g.total_s for p, g in both]):.4f}; better on "
          f"{sum(p.total_s < g.total_s - 1e-3 for p, g in both)}, worse on "
          f"{sum(p.total_s > g.total_s + 1e-3 for p, g in both)} of {len(both)} tables both finish")
    print(f"training wall time {train_s:.1f} s ({learner.n_values:,} parameters); decision time "
          f"{1e3 * np.median(chooser.seconds):.3f} ms per call (median of {len(chooser.seconds)}), "
          f"{1e3 * np.mean(chooser.seconds):.3f} ms mean")


if __name__ == "__main__":
    main()
