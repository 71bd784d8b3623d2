"""Throughput of lvibra evaluate and lvibra audit on Ray and on the local process pool, against
one process (the peer) in the same run, and that every backend gives the same figures.

Evaluate: a Panda 3x3 policy (trained here briefly unless --policy is given: throughput does not
depend on how good it is) on --tables seeded tables. Audit: --episodes seeded Panda 2x2 episodes
with 12 people per minute, each run and audited at 1 ms.

    python bench/scale.py [--workers 2] [--tables 20000] [--episodes 32] [--policy FILE]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from lvibra.cell.spec import load_cell
from lvibra.learning.tabular.train import target_for, train_policy
from lvibra.motion.build import build_motion_model
from lvibra.scale.campaign import run_campaign
from lvibra.scale.evaluate import evaluate_policy
from lvibra.scale.runner import Runner


def timed(job, runners: dict[str, Runner]) -> dict[str, tuple[float, object]]:
    """Each runner's time of ``job``; last, Ray's once it is already running (its start apart)."""
    import ray

    out = {}
    for name, runner in runners.items():
        t0 = time.perf_counter()
        result = job(runner)
        out[name] = (time.perf_counter() - t0, result)
    workers = runners[next(n for n in runners if n.startswith("Ray"))].n_workers
    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    start = time.perf_counter() - t0
    try:
        t0 = time.perf_counter()
        result = job(Runner("ray", workers))
        out[f"Ray, started ({start:.1f} s) before"] = (time.perf_counter() - t0, result)
    finally:
        ray.shutdown()
    return out


def report(what: str, unit: str, count: int, results: dict[str, tuple[float, object]], same) -> None:
    peer = results["one process"][0]
    reference = results["one process"][1]
    for name, (seconds, result) in results.items():
        print(f"  {name:<28} {seconds:8.1f} s  {count / seconds:10.1f} {unit}/s  {peer / seconds:5.2f}x one process  "
              f"same figures: {'yes' if same(result, reference) else 'NO'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tables", type=int, default=20000)
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--policy", type=str, default=None, help="a Panda 3x3 policy file")
    args = parser.parse_args()
    runners = {"one process": Runner("local"), f"pool, {args.workers} workers": Runner("pool", args.workers),
               f"Ray, {args.workers} CPUs": Runner("ray", args.workers)}
    print("every run includes its start-up: spawning the pool's workers (each imports lvibra and reads the motion "
          "model) or starting Ray")
    with tempfile.TemporaryDirectory() as tmp:
        policy = args.policy
        if policy is None:
            spec = load_cell("panda", 3, 3)
            target = target_for(spec, build_motion_model(spec), "time")
            policy = str(Path(tmp) / "p3.npz")
            t0 = time.perf_counter()
            train_policy(target, target.config(episodes=200_000, seed=0), policy)
            print(f"trained a 3x3 policy, 200,000 episodes, in {time.perf_counter() - t0:.1f} s")
        results = timed(lambda r: evaluate_policy("panda", 3, 3, policy, args.tables, seed=0, runner=r), runners)
        summary = results["one process"][1].summary()
        print(f"evaluate: Panda 3x3, {args.tables:,} seeded tables (learned / optimum mean {summary['mean_ratio']:.4f}, "
              f"{summary['finished']:,} finished)")
        report("evaluate", "tables", args.tables, results, lambda a, b: a.csv() == b.csv())
    results = timed(lambda r: run_campaign("panda", 2, 2, args.episodes, 0, runner=r), runners)
    summary = results["one process"][1].summary()
    print(f"audit: Panda 2x2, {args.episodes} episodes with 12 people per minute ({summary['samples']:,} samples, "
          f"worst d - S_p {summary['worst_margin_m']:.4f} m, {len(summary['violations'])} failed)")
    report("audit", "episodes", args.episodes, results, lambda a, b: a.records == b.records)


if __name__ == "__main__":
    main()
