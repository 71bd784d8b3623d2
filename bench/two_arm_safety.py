"""The two-arm simulation's safety figures: 50 seeded episodes (the first 24 are those of
tests/sim/test_team.py: panda2 on a 3x2 grid, half with people, greedy and fixed), run in two
processes and checked by the test's own per-episode checks (the arm-arm distance from Pinocchio's geometry
placements as capsules, at every 1 ms sample; the single-arm people audit per arm).

Prints how close the arms came at a control tick by the simulator's python-fcl and by the
test's capsules (the peer: two independent computations of one distance), how long they worked
side by side, and the smallest d - S_p of an arm in motion near a person [m].

    python bench/two_arm_safety.py [--episodes 50]
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tests.sim.test_team as episodes
from lvibra.cell.shared import load_shared_cell
from lvibra.task.build import build_team


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50, help="seeded episodes 0..N-1 (default 50)")
    count = parser.parse_args().episodes
    spec = load_shared_cell("panda2", episodes.ROWS, episodes.COLS)
    episodes._SCENE[:] = [episodes.CellScene.of_team(spec, build_team(spec))]
    with multiprocessing.get_context("fork").Pool(2) as pool:
        facts = pool.map(episodes._episode, range(count), chunksize=1)
    people = [f for f in facts if f["people"]]
    print(f"{len(facts)} episodes on panda2 {episodes.ROWS}x{episodes.COLS}; {len(people)} with people "
          f"({episodes.RATE:g} per minute), who came into {sum(f['human_events'] > 0 for f in facts)} and stopped an "
          f"arm {sum(f['preemptions'] for f in facts)} times; {sum(f['done'] for f in facts)} finished")
    print(f"closest the arms came at a control tick [m]: python-fcl {min(f['sim_distance'] for f in facts):.4f}, "
          f"capsules {min(f['tick_distance'] for f in facts):.4f}; median of the episodes' closest "
          f"{statistics.median(f['tick_distance'] for f in facts):.4f}")
    print(f"every 1 ms sample apart: {all(f['min_distance'] > 0 for f in facts)}; cells held by both: "
          f"{sum(len(f['held_by_both']) for f in facts)}")
    print(f"both arms in an action at once: in {sum(f['concurrent'] > 0 for f in facts)} episodes, "
          f"{sum(f['concurrent'] for f in facts):.1f} of {sum(f['end_s'] for f in facts):.1f} simulated seconds")
    margins = [a["margin"] for f in facts for a in f["audits"] if a["checked"]]
    print(f"smallest d - S_p of an arm in task motion near a person: {min(margins):.4f} m")


if __name__ == "__main__":
    main()
