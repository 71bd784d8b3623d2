"""Environment steps per second of the two-arm game (panda2): the jitted, vmapped JAX step of
:mod:`lvibra.learning.neural.team_jax` against the plain Python ``Team.step`` loop, same game, same run.

    python bench/team_jax_env.py [--rows 2 --cols 2] [--games 4096] [--steps 100] [--repeats 5]
                                 [--python-steps 50000] [--seed 0]

Both play random allowed actions (uniform among the mask's) and start a game again from a
random table with a piece (each cell uniform over *, P, T, PT, drawn again without a piece)
when its task is done, the arms are locked or the game reaches Team's decision limit. An
environment step is one decision of one game: for JAX, ``--games`` games step at once in a
``lax.scan`` of ``--steps`` decisions, and the time [s] covers the mask, the action draw, the
step and the restarts, not the compilation (timed apart). The Python loop reads
``Team.options`` (Team memoises each state's mask, as in training) after a warm-up of a
quarter of its steps. Finished tasks and their mean makespan [s] are printed for both: the same
random play, so they should agree within sampling noise.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from lvibra.cell.shared import load_shared_cell
from lvibra.cell.table import IS_PIECE, Content, TableState
from lvibra.learning.neural import team_jax as tj
from lvibra.task.build import build_team
from lvibra.task.game import Team


def _jax_play(jt: tj.JaxTeam, games: int, steps: int, limit: int):
    """A jitted ``(state, decisions, elapsed, key) -> (carry, (decisions made, tasks done,
    their makespans summed [ticks]))`` of ``steps`` decisions of every game."""
    mask = jax.vmap(tj.mask, in_axes=(None, 0, 0))
    step = jax.vmap(tj.step, in_axes=(None, 0, 0))
    start = jax.vmap(tj.start, in_axes=(None, 0))

    def one(carry, _):
        state, decisions, elapsed, key = carry
        key, pick, fresh_key = jax.random.split(key, 3)
        allowed = mask(jt, state, jax.vmap(tj.turn)(state))
        count = allowed.sum(axis=1)
        can = count > 0
        # Uniform among the allowed: the r-th of them, r uniform below their count.
        r = jnp.floor(jax.random.uniform(pick, (games,)) * count)
        action = jnp.argmax(jnp.cumsum(allowed, axis=1) > r[:, None], axis=1)
        state, ticks, done = step(jt, state, action)
        decisions, elapsed = decisions + 1, elapsed + ticks
        over = done | ~can | (decisions >= limit)
        fresh = start(jt, tj.random_table(fresh_key, jt.n_cells, (games,)))
        state = jax.tree.map(lambda a, b: jnp.where(over.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), fresh, state)
        figures = (can.sum(), (done & can).sum(), jnp.where(done & can, elapsed, 0).sum())
        return (state, jnp.where(over, 0, decisions), jnp.where(over, 0, elapsed), key), figures

    @jax.jit
    def play(state, decisions, elapsed, key):
        carry, (made, finished, makespans) = jax.lax.scan(one, (state, decisions, elapsed, key), None, length=steps)
        return carry, (made.sum(), finished.sum(), makespans.sum())

    return play


def _random_table(rng: np.random.Generator, team: Team) -> TableState:
    layout = team.layout
    while True:
        digits = rng.integers(0, 4, layout.n_cells)
        if IS_PIECE[digits].any():
            return TableState(layout.rows, layout.cols, tuple(Content(int(d)) for d in digits))


def _python_play(team: Team, steps: int, rng: np.random.Generator) -> tuple[int, int, int]:
    """``steps`` random decisions of one game at a time: (decisions made, tasks done, their
    makespans summed [ticks])."""
    limit = team.decision_limit()
    state, decisions, elapsed = team.start(_random_table(rng, team)), 0, 0
    made = finished = makespans = 0
    for _ in range(steps):
        options = team.options(state, team.turn(state))  # type: ignore[arg-type]
        if options:
            state, ticks = team.step(state, options[int(rng.integers(len(options)))], checked=False)
            decisions, elapsed, made = decisions + 1, elapsed + ticks, made + 1
        if team.done(state):
            finished, makespans = finished + 1, makespans + elapsed
        if not options or team.done(state) or decisions >= limit:
            state, decisions, elapsed = team.start(_random_table(rng, team)), 0, 0
    return made, finished, makespans


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=2)
    parser.add_argument("--cols", type=int, default=2)
    parser.add_argument("--games", type=int, default=4096, help="games stepped at once by JAX")
    parser.add_argument("--steps", type=int, default=100, help="decisions per game in one jitted call")
    parser.add_argument("--repeats", type=int, default=5, help="timed jitted calls")
    parser.add_argument("--python-steps", type=int, default=50_000, help="decisions of the timed Python loop")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    team = build_team(load_shared_cell("panda2", args.rows, args.cols))
    jt = tj.JaxTeam.of(team)
    print(f"panda2 {args.rows}x{args.cols}: {team.n_actions} actions per arm, {team.durations.shape[1]} activities; "
          f"JAX {jax.__version__} on {jax.devices()[0].platform}; decision limit {team.decision_limit()}")

    rng = np.random.default_rng(args.seed)
    _python_play(team, args.python_steps // 4, rng)  # fills Team's mask memo, as a long training run would
    t0 = time.perf_counter()
    made, finished, makespans = _python_play(team, args.python_steps, rng)
    py_s = time.perf_counter() - t0
    py_rate = made / py_s
    print(f"plain Python Team.step loop (1 game at a time): {py_rate:12,.0f} env steps/s "
          f"({made:,} decisions in {py_s:.2f} s; {finished:,} tasks done, mean makespan "
          f"{team.seconds(makespans) / max(finished, 1):.2f} s)")

    play = _jax_play(jt, args.games, args.steps, team.decision_limit())
    key = jax.random.key(args.seed)
    key, sub = jax.random.split(key)
    carry = (tj.batched_start(jt, tj.random_table(sub, jt.n_cells, (args.games,))),
             jnp.zeros(args.games, jnp.int32), jnp.zeros(args.games, jnp.int32), key)
    t0 = time.perf_counter()
    carry, _ = jax.block_until_ready(play(*carry))
    compile_s = time.perf_counter() - t0
    made = finished = makespans = 0
    t0 = time.perf_counter()
    for _ in range(args.repeats):
        carry, figures = jax.block_until_ready(play(*carry))
        made, finished, makespans = (x + int(f) for x, f in zip((made, finished, makespans), figures, strict=True))
    jax_s = time.perf_counter() - t0
    jax_rate = made / jax_s
    print(f"jitted, vmapped JAX step ({args.games} games at once): {jax_rate:12,.0f} env steps/s "
          f"({made:,} decisions in {jax_s:.2f} s, first call with compilation {compile_s:.1f} s; {finished:,} tasks done, "
          f"mean makespan {team.seconds(makespans) / max(finished, 1):.2f} s)")
    print(f"speed-up of the JAX step over the plain Python loop: {jax_rate / py_rate:.1f}x")


if __name__ == "__main__":
    main()
