"""Paper setting (two-cell grid, section 6): episodes and Q-updates until the greedy policy is
optimal and stops changing, over seeds, against the paper's "less than 20000 iterations".

    python bench/convergence.py [--seeds 10] [--episodes 20000]
"""

from __future__ import annotations

import argparse
import statistics
import time

from lvibra.learning.paper import reproduce_table1

PAPER_ITERATIONS = 20_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=20_000)
    args = parser.parse_args()
    for shaping in ("table1", "text"):
        updates, episodes, optimal, changes = [], [], 0, []
        t0 = time.perf_counter()
        for seed in range(args.seeds):
            r = reproduce_table1(episodes=args.episodes, seed=seed, shaping=shaping)
            optimal += r.greedy_optimal
            changes.append(r.last_change)
            if r.greedy_optimal:
                updates.append(r.iterations)
                episodes.append(r.episodes_to_converge)
        seconds = time.perf_counter() - t0
        print(
            f"{shaping:>6} shaping, {args.seeds} seeds x {args.episodes} episodes: greedy policy optimal at the end "
            f"in {optimal}/{args.seeds}; optimal for good after {statistics.mean(updates or [0]):8.0f} Q-updates "
            f"(max {max(updates or [0])}) = {statistics.mean(episodes or [0]):6.0f} episodes (max {max(episodes or [0])}); "
            f"paper: < {PAPER_ITERATIONS} iterations -> "
            f"{'holds' if optimal == args.seeds and max(updates) < PAPER_ITERATIONS else 'does NOT hold'} for every seed; "
            f"last change of any argmax (ties included) at {statistics.mean(changes):8.0f}   [{seconds:.1f} s]"
        )


if __name__ == "__main__":
    main()
