"""Two Pandas on one table: the central neural learner (lvibra.learning.neural.team_neural),
alone and with search on top (``plan --search K``, and ``--time-limit S`` from it), against the
exact two-arm makespan (A*, the peer) where it runs and the best known plan beyond, beside the
greedy rule and the faster arm alone, on seeded tables.

    python bench/team_neural.py [--cell panda2] [--grid 3x3] [--steps 1000000] [--seed 0]
                                [--tables 100] [--envs 256 --updates 4 --batch 512 --n-step 8
                                --hidden 64] [--save LEARNER.npz | --load LEARNER.npz]
                                [--search 256] [--time-limit 2] [--best-time-limit 20]
    python bench/team_neural.py --cell panda2_dense --grid 4x4 --steps 1500000

Trains on the grid with the given decisions and seed (or loads a learner saved by ``--save``),
then plans every table (on 2x2 all 240 with a piece, on a larger grid ``--tables`` seeded random
tables with a piece, each cell uniform over *, P, T, PT; seed 1) with:

* ``learned``: greedy play of the learner (``task.play.run``);
* ``+K rollouts``: the best of K rollouts of the learner (``team_search.rollout_search``);
* ``+ A* S s``: the exact search within S seconds a table, from the best rollout and with the
  learner's plays as its incumbents (``team_anytime.anytime``; ``plan --search K --time-limit S``);
* ``+ beam S s``: the beam search guided by the learner's value within S seconds, from the same
  rollout (``team_beam.beam_search``), with its own proven bound;
* ``greedy``, the rule, and ``one arm``, the faster arm alone (its single-arm optimum, the other
  at home: what a second arm has to beat).

The yardstick: up to 3x3 the exact A*. Beyond, where A* outgrows memory, the best known plan:
the least makespan of the exact search alone within ``--best-time-limit`` seconds a table and
of every plan above; beside it the proven bound (the largest of ``team_bound.TeamBound`` at the
start and the searches' proven lower bounds: no plan finishes sooner), so best known / bound is
how far the yardstick itself can be above the minimum. Printed: each method's makespan over the
yardstick (mean, worst, tables within 1 %), the tables it finishes, its wall time per plan [s],
the learner against greedy, the training wall time [s] and the learner's time per decision [ms]
(compilation apart).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.neural.team_beam import beam_search
from lvibra.learning.neural.team_neural import NeuralTeamLearner, game_config, train_team_neural
from lvibra.learning.neural.team_search import best_rollout, rollout_search
from lvibra.learning.solvers.team_anytime import anytime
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
    return (f"{name:<18} / {peer}: mean {r.mean():.4f} worst {r.max():.4f}, within 1 % on {np.sum(r <= 1.01)}; "
            f"finished {sum(p.done for p in plans)} of {len(plans)}")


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
    parser.add_argument("--search", type=int, default=256, help="rollouts of the learner per table (plan --search)")
    parser.add_argument("--time-limit", type=float, default=2.0, help="the exact search from the rollouts [s a table]")
    parser.add_argument("--best-time-limit", type=float, default=20.0,
                        help="beyond 3x3: the exact search alone, the best known's source [s a table]")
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
    report_plans(team, learner, tables_for(rows, cols, args.tables), args, train_s)


def _timed(plan_one, tables):  # type: ignore[no-untyped-def]
    """Each table's plan by ``plan_one`` and the wall time of each [s]."""
    plans, seconds = [], []
    for t in tables:
        t0 = time.perf_counter()
        plans.append(plan_one(t))
        seconds.append(time.perf_counter() - t0)
    return plans, np.array(seconds)


def report_plans(team: Team, learner: NeuralTeamLearner, tables: list[TableState], args: argparse.Namespace,
                 train_s: float) -> None:
    """Plan every table with the learner alone, with its rollouts, with the exact search from them within
    ``--time-limit``, with greedy and with the faster arm alone; print each against the yardstick."""
    rows, cols = team.layout.rows, team.layout.cols
    chooser = TimedChooser(learner)
    learner.act(team, team.start(tables[0]), 0, team.mask(team.start(tables[0]), 0))  # compiles the decision
    rollout_search(learner, team, tables[0], args.search)  # compiles the K rollouts
    beam_search(learner, team, tables[0], 1.0)  # compiles the beam's values
    methods = {
        "learned": lambda t: run(team, t, chooser, "policy"),
        f"+{args.search} rollouts": lambda t: rollout_search(learner, team, t, args.search),
        f"+ A* {args.time_limit:g} s": lambda t: anytime(team, t, args.time_limit, chooser=learner, solver="policy",
                                                          incumbent=best_rollout(learner, team, t, args.search)),
        f"+ beam {args.time_limit:g} s": lambda t: beam_search(learner, team, t, args.time_limit,
                                                               incumbent=best_rollout(learner, team, t, args.search)),
        "greedy": lambda t: run(team, t, RULES["greedy"], "greedy"),
        "one arm": lambda t: one_arm(team, t),
    }
    timed = {name: _timed(plan_one, tables) for name, plan_one in methods.items()}
    bound = [bound_for(team)(team.start(t)) * team.period for t in tables]
    n = len(tables)
    searched = timed[f"+ A* {args.time_limit:g} s"][0]
    if rows * cols <= EXACT_CELLS:
        best, exact_s = _timed(lambda t: exact(team, t), tables)
        assert all(b.done for b in best)
        yardstick, peer = [b.total_s for b in best], "exact"
        print(f"{n} tables; peer: exact (A*), {exact_s.mean():.3f} s a table, mean makespan {np.mean(yardstick):.3f} s; "
              f"exact / bound at the start: mean {np.mean(np.array(yardstick) / bound):.4f}")
        below = sum(int(np.sum(_ratios(p, yardstick) < 1 - 1e-9)) for p, _ in timed.values())
        print(f"plans below exact: {below} (never, if the bench is sound)")
    else:
        known, known_s = _timed(lambda t: anytime(team, t, args.best_time_limit), tables)
        yardstick = [min([k.total_s] + [p[i].total_s for p, _ in timed.values() if p[i].done])
                     for i, k in enumerate(known)]
        beamed = timed[f"+ beam {args.time_limit:g} s"][0]
        proven = [max(b, k.lower_bound_s or 0.0, s.lower_bound_s or 0.0, m.lower_bound_s or 0.0)
                  for b, k, s, m in zip(bound, known, searched, beamed, strict=True)]
        peer = "best known"
        print(f"{n} tables; peer: the best known plan (of the exact search within {args.best_time_limit:g} s, "
              f"{known_s.mean():.1f} s a table, and every plan below); proven optimal on "
              f"{sum(abs(y - p) <= 1e-9 for y, p in zip(yardstick, proven, strict=True))}; best known / proven bound: "
              f"mean {np.mean(np.array(yardstick) / proven):.4f} worst {np.max(np.array(yardstick) / proven):.4f}")
        print(_line("A* alone", known, yardstick, peer) + f"; {known_s.mean():.2f} s a plan")
        print(_line("+ A* / bound", searched, proven, "bound"))
        beamed = timed[f"+ beam {args.time_limit:g} s"][0]
        print(f"proven bounds / the proven bound: A* from the rollouts mean "
              f"{np.mean([s.lower_bound_s / p for s, p in zip(searched, proven, strict=True)]):.4f}, the beam "
              f"{np.mean([b.lower_bound_s / p for b, p in zip(beamed, proven, strict=True)]):.4f}")
    for name, (plans, seconds) in timed.items():
        print(_line(name, plans, yardstick, peer) + f"; {seconds.mean():.3f} s a plan (worst {seconds.max():.3f})")
    learned, greedy = timed["learned"][0], timed["greedy"][0]
    both = [(p, g) for p, g in zip(learned, greedy, strict=True) if p.done and g.done]
    print(f"learned / greedy: mean {np.mean([p.total_s / g.total_s for p, g in both]):.4f}; better on "
          f"{sum(p.total_s < g.total_s - 1e-3 for p, g in both)}, worse on "
          f"{sum(p.total_s > g.total_s + 1e-3 for p, g in both)} of {len(both)} tables both finish")
    print(f"training wall time {train_s:.1f} s ({learner.n_values:,} parameters); decision time "
          f"{1e3 * np.median(chooser.seconds):.3f} ms per call (median of {len(chooser.seconds)})")


if __name__ == "__main__":
    main()
