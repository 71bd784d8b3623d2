"""The compact learner's figures: learned / optimum per grid size, the jitted environment's
throughput against the plain Python step, and the time of one decision.

    python bench/neural.py POLICY.npz --cell panda_dense --sizes 4x4,5x5,6x6 --tables 200

Learned: greedy plans of the policy executed on each size's motion model (real durations),
over seeded random tables (every cell *, P, T, PT alike, at least one piece), against the
closed-form optimum (lvibra.learning.solvers.closed_form). Also counted: unfinished tables, and T
cells cleaned that block nothing (a clean on a cell that holds plain trash).
Throughput: environment steps per second of jax_cell.step, vmapped over 4096 episodes and
scanned, against lvibra.learning.mdp.step in a Python loop on the same grid, in the same run.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from lvibra.cell.spec import load_cell
from lvibra.cell.table import Content, TableState
from lvibra.learning.mdp import ActionTimes, step
from lvibra.learning.modes import Solver
from lvibra.learning.neural import jax_cell
from lvibra.learning.neural.neural_policy import load_neural_policy
from lvibra.learning.neural.neural_train import held_out_tables, parse_sizes
from lvibra.learning.plan import run_controller
from lvibra.learning.solvers.closed_form import closed_form_plan
from lvibra.motion.build import build_motion_model


def learned_figures(policy, model, tables: int, seed: int) -> str:
    controller = policy.controller(model)
    layout = model.layout
    ratios, unfinished, wasted, decide = [], 0, 0, []
    for cells in held_out_tables(layout.n_cells, tables, seed):
        table = TableState(layout.rows, layout.cols, tuple(Content(int(c)) for c in cells))
        t0 = time.perf_counter()
        plan = run_controller(model, table, controller, Solver.POLICY)
        decide.append((time.perf_counter() - t0) / max(1, len(plan.steps)))
        if not plan.done:
            unfinished += 1
            continue
        ratios.append(plan.total_s / closed_form_plan(model, table).total_s)
        before = table
        for s in plan.steps:
            if s.action == "clean" and before.cells[int(s.cell[1:])] == Content.TRASH:
                wasted += 1
            before = s.table_after
    r = np.array(ratios)
    return (f"{layout.rows}x{layout.cols}: learned/optimum mean {r.mean():.5f} worst {r.max():.5f} "
            f"(optimal on {np.sum(r < 1 + 1e-9)} of {len(r)}), unfinished {unfinished} of {tables}, "
            f"T cleaned that block nothing {wasted}; one decision + its step {1e3 * np.median(decide):.3f} ms (median)")


def throughput(model, envs: int = 4096, steps: int = 200) -> str:
    layout = model.layout
    arrays = jax_cell.cell_arrays([layout], [ActionTimes.of(model)])

    def run(key):
        state = jax.vmap(jax_cell.reset, in_axes=(0, None))(jax.random.split(key, envs), arrays)

        def body(s, k):
            mask = jax.vmap(jax_cell.valid_mask, in_axes=(None, 0))(arrays, s)
            a = jnp.argmax(jnp.where(mask, jax.random.uniform(k, mask.shape), -1.0), axis=-1)
            s, r = jax.vmap(jax_cell.step, in_axes=(None, 0, 0))(arrays, s, a)
            return s, r.sum()

        return jax.lax.scan(body, state, jax.random.split(key, steps))[1].sum()

    fast = jax.jit(run)
    fast(jax.random.PRNGKey(0)).block_until_ready()  # compile
    t0 = time.perf_counter()
    fast(jax.random.PRNGKey(1)).block_until_ready()
    jitted = envs * steps / (time.perf_counter() - t0)
    rng = np.random.default_rng(0)
    table = TableState(layout.rows, layout.cols, tuple(Content(int(c)) for c in rng.integers(0, 4, layout.n_cells)))
    location, n, t0 = layout.start_location, 20_000, time.perf_counter()
    for _ in range(n):
        valid = np.flatnonzero(layout.valid_mask(location))
        out = step(model, location, table, int(rng.choice(valid)))
        location, table = out.location, out.table
        if table.done:
            location = layout.start_location
            table = TableState(layout.rows, layout.cols, tuple(Content(int(c)) for c in rng.integers(0, 4, layout.n_cells)))
    python = n / (time.perf_counter() - t0)
    return (f"{layout.rows}x{layout.cols} environment: jitted, {envs} episodes vmapped {jitted:,.0f} steps/s; "
            f"plain Python lvibra.learning.mdp.step {python:,.0f} steps/s; ratio {jitted / python:,.0f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy")
    parser.add_argument("--cell", default="panda_dense")
    parser.add_argument("--sizes", default="4x4,5x5,6x6")
    parser.add_argument("--tables", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0, help="seed of the evaluation tables")
    args = parser.parse_args()
    policy = load_neural_policy(args.policy)
    spec = load_cell(args.cell)
    grids = [spec.with_grid(r, c) for r, c in parse_sizes(args.sizes)]
    for grid in grids:
        policy.check_cell(grid)
    print(f"policy {args.policy}: {policy.architecture.value} network, {policy.n_parameters:,} parameters, learned on "
          f"{policy.cell} {','.join(policy.sizes)} ({policy.config.iterations * policy.config.envs:,} steps, seed "
          f"{policy.config.seed}); yardstick: the closed-form optimum")
    models = [build_motion_model(grid) for grid in grids]
    for model in models:
        print(learned_figures(policy, model, args.tables, args.seed), flush=True)
    print(throughput(models[0]))


if __name__ == "__main__":
    main()
