"""Simulated seconds per wall second of the cell simulation, and where the wall time goes.

Runs the society on random seeded tables of the Panda 3x3 cell with people coming in at a
high rate, then once more without people (the peer: the same tasks, no collision checks), and
reports simulated seconds per wall second for both (aim: at least 100x real time with people).
A second pass with light timers on the library calls splits the wall time into FCL (distance
queries and the person's collision objects), Ruckig (planning, brakes, evaluating segments),
Pinocchio (the robot speeds and stopping paths of S_p), the society (message delivery and the
agents' decisions) and the rest (the human model, the event loop, bookkeeping).

    python bench/simulate.py [--rows 3 --cols 3] [--episodes 30] [--humans 12]
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict

import numpy as np

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.collision.world import CollisionWorld
from lvibra.motion import ruckig_adapter
from lvibra.motion.build import build_motion_model
from lvibra.sim import arm, monitor
from lvibra.sim.human import Human
from lvibra.sim.simulator import CellSimulator
from lvibra.society import camera, control, society, workers

AIM = 100.0


def tables(rows: int, cols: int, episodes: int) -> list[TableState]:
    return [TableState.random(rows, cols, np.random.default_rng(1000 + episode)) for episode in range(episodes)]


def run(sim: CellSimulator, starts: list[TableState], humans: float) -> tuple[float, float, int, int]:
    """(simulated s, wall s, preemptions, people) over all episodes."""
    simulated, preemptions, people = 0.0, 0, 0
    t0 = time.perf_counter()
    for seed, table in enumerate(starts):
        result = sim.run(table, "fixed", humans_per_min=humans, seed=seed, time_limit_s=600.0)
        simulated += result.total_s
        preemptions += result.preemptions
        people += result.human_events
    return simulated, time.perf_counter() - t0, preemptions, people


def timed(category: str, totals: dict[str, float], depth: list[int], fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if depth[0]:
            return fn(*args, **kwargs)  # inside another timed call: counted there
        depth[0] += 1
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[category] += time.perf_counter() - t0
            depth[0] -= 1

    return wrapper


def instrument(totals: dict[str, float]) -> list[tuple[object, str, object]]:
    """Wrap the library calls of each category; returns what to restore."""
    depth = [0]
    targets = [
        ("FCL", CollisionWorld, "distance_to_group"),
        ("FCL", Human, "collision_objects"),
        ("Ruckig", arm, "plan_segment"),
        ("Ruckig", arm, "plan_path_brake"),
        ("Ruckig", ruckig_adapter.Segment, "at"),
        ("Ruckig", ruckig_adapter.Segment, "path_state"),
        ("Ruckig", ruckig_adapter.Segment, "sample"),
        ("Pinocchio", monitor, "surface_speed"),
        ("Pinocchio", monitor, "surface_path_length"),
        # The collision agent's watch and hold are not timed here: they wrap its sensing, which
        # the FCL, Ruckig and Pinocchio rows count.
        ("society", society.Society, "deliver"),
        ("society", workers.WorkerAgent, "decide"),
        ("society", workers.WorkerAgent, "want_arm"),
        ("society", workers.WorkerAgent, "report"),
        ("society", control.ControlAgent, "decide"),
        ("society", camera.CameraAgent, "look"),
    ]
    saved = []
    for category, owner, name in targets:
        original = owner.__dict__[name]
        function = original.__func__ if isinstance(original, staticmethod) else original
        wrapped = timed(category, totals, depth, function)
        setattr(owner, name, staticmethod(wrapped) if isinstance(original, staticmethod) else wrapped)
        saved.append((owner, name, original))
    return saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=3)
    parser.add_argument("--cols", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--humans", type=float, default=12.0, help="people per minute")
    args = parser.parse_args()
    spec = load_cell("panda", args.rows, args.cols)
    sim = CellSimulator(spec, build_motion_model(spec))
    starts = tables(args.rows, args.cols, args.episodes)
    print(f"Panda {args.rows}x{args.cols}, {args.episodes} random tables, fixed authority, control tick "
          f"{spec.safety.control_tick * 1000:.0f} ms")

    simulated, wall, preemptions, people = run(sim, starts, args.humans)
    speed = simulated / wall
    print(f"with people ({args.humans:g}/min): {simulated:8.1f} simulated s in {wall:6.2f} wall s = "
          f"{speed:7.1f}x real time ({people} people, {preemptions} preemptions)")
    quiet_sim, quiet_wall, _, _ = run(sim, starts, 0.0)
    print(f"without people (peer):  {quiet_sim:8.1f} simulated s in {quiet_wall:6.2f} wall s = "
          f"{quiet_sim / quiet_wall:7.1f}x real time")
    print(f"aim >= {AIM:.0f}x real time with people: {'met' if speed >= AIM else 'MISSED'}; "
          f"people cost {wall / quiet_wall:.1f}x the wall time of the same tasks alone "
          f"(their tasks also take {simulated / quiet_sim:.2f}x as long)")

    totals: dict[str, float] = defaultdict(float)
    saved = instrument(totals)
    try:
        _, timed_wall, _, _ = run(sim, starts, args.humans)
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)
    rest = timed_wall - sum(totals.values())
    print(f"share of wall time with people (timed pass, {timed_wall:.2f} s):")
    for category in ("FCL", "Ruckig", "Pinocchio", "society"):
        print(f"  {category:<10} {totals[category] / timed_wall:6.1%}  ({totals[category]:.2f} s)")
    print(f"  {'rest':<10} {rest / timed_wall:6.1%}  ({rest:.2f} s: human model, event loop, timeline)")


if __name__ == "__main__":
    main()
