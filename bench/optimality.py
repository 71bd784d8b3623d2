"""Task time of the learned policy, the greedy baseline and VIBRA's fixed authority, as ratios
to the exact optimum, on seeded random start tables (Panda, 2x2 and 3x3), and L-VIBRA's saving
over VIBRA. Trains the policies unless given (train a 3x3 one with `lvibra train --rows 3
--cols 3 -o p3.npz` and pass `--policy3 p3.npz`).

    python bench/optimality.py [--tables 1000] [--episodes3 60000000] [--policy3 FILE]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from lvibra.cell.spec import load_cell
from lvibra.learning.policy import load_policy
from lvibra.learning.solvers.baselines import fixed_controller, greedy_controller
from lvibra.learning.solvers.exact import value_iteration
from lvibra.learning.tabular.qlearning import rollout
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.motion.build import build_motion_model

AIM_GAP_3X3 = 0.01


def controller_policy(mdp, controller) -> np.ndarray:
    """A rule-based controller tabulated over every state that holds a piece."""
    policy = np.zeros(mdp.n_states, dtype=np.int64)
    for s in np.flatnonzero(~mdp.terminal):
        location, table = mdp.decode(s)
        policy[s] = controller(location, table)
    return policy


def grid(size: int, tables: int, episodes: int | None, policy_file: str | None) -> None:
    spec = load_cell("panda", size, size)
    model = build_motion_model(spec)
    target = target_for(spec, model, "time")
    mdp = target.mdp
    t0 = time.perf_counter()
    optimum = value_iteration(mdp)
    solve_s = time.perf_counter() - t0
    rng = np.random.default_rng(2026)
    codes = mdp.non_terminal_configs
    starts = mdp.start_states(codes[rng.integers(len(codes), size=tables)])
    best = -optimum.v[starts]

    if policy_file:
        policy = load_policy(policy_file)
        policy.check(target.identity)
        learned, train_note = policy.learner.greedy, f"policy {policy_file} ({policy.meta.episodes:,} episodes)"
    else:
        config = target.config(episodes=episodes, seed=0)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            policy, state = train_policy(target, config, Path(tmp) / "p.npz")
            seconds = time.perf_counter() - t0
        learned = policy.learner.greedy
        train_note = (f"trained {config.episodes:,} episodes x {config.envs} parallel, "
                      f"{state.updates:,} Q-updates in {seconds:.1f} s")

    print(f"Panda {size}x{size}: {mdp.n_states:,} states; exact optimum by value iteration in {solve_s:.1f} s; "
          f"{tables} seeded random start tables with a piece; {train_note}")
    results, finished = {}, {}
    for name, policy_table in (
        ("learned (L-VIBRA)", learned),
        ("greedy", controller_policy(mdp, greedy_controller(model))),
        ("fixed (VIBRA)", controller_policy(mdp, fixed_controller(model))),
    ):
        times, done = rollout(mdp, policy_table, starts)
        ratio = np.where(done, times / best, np.inf)
        results[name], finished[name] = times, done
        finite = ratio[np.isfinite(ratio)]
        print(f"  {name:<18} task time / optimum: mean {np.mean(ratio):.4f}  worst {np.max(ratio):.4f}  "
              f"optimal on {np.mean(np.isclose(times, best, atol=1e-9)):6.1%}  finished {np.mean(done):6.1%}"
              + (f"  (mean over finished {np.mean(finite):.4f})" if not done.all() else ""))
    both = finished["learned (L-VIBRA)"] & finished["fixed (VIBRA)"]
    learned, fixed = results["learned (L-VIBRA)"][both], results["fixed (VIBRA)"][both]
    print(f"  L-VIBRA's saving over VIBRA: {1 - learned.sum() / fixed.sum():.1%} of the total task time "
          f"({fixed.mean():.3f} s -> {learned.mean():.3f} s per table, over the {both.sum()} tables both finish); "
          f"exact optimum mean {best[both].mean():.3f} s")
    if size == 3:
        done = finished["learned (L-VIBRA)"]
        gap = np.mean(results["learned (L-VIBRA)"][done] / best[done]) - 1
        verdict = "met" if done.all() and gap <= AIM_GAP_3X3 else "MISSED"
        print(f"  aim 3x3: mean gap <= {AIM_GAP_3X3:.0%} on every table: {verdict} (gap {gap:.2%} over the "
              f"{done.sum()} finished tables; {np.sum(~done)} not finished)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=1000)
    parser.add_argument("--episodes3", type=int, default=None, help="3x3 training episodes")
    parser.add_argument("--policy3", type=str, default=None, help="a trained 3x3 policy file")
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 3])
    args = parser.parse_args()
    for size in args.sizes:
        grid(size, args.tables, args.episodes3 if size == 3 else None, args.policy3 if size == 3 else None)


if __name__ == "__main__":
    main()
