"""Training the compact learner, top to bottom: grids, held-out tables, chunks, checkpoints, file.

A run learns on one or several grid sizes of a cell at once (each size's motion model gives
its durations; the sizes share one batch of episodes). Between compiled chunks it evaluates
greedy play on held-out tables of every size against the closed-form optimum (the learning
curve), reports progress and, every ``checkpoint_every`` seconds, writes the whole runner
state to ``<policy>.checkpoint.npz``. A signal (Ctrl-C, SIGTERM) ends the run at the next
chunk boundary with a checkpoint; ``resume`` continues from it to the same policy bytes an
uninterrupted run writes. The run holds the output's lock throughout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lvibra._version import __version__
from lvibra.cell.spec import CellSpec
from lvibra.cell.table import Content
from lvibra.errors import ParameterError
from lvibra.io import check_writable
from lvibra.learning.mdp import ActionTimes
from lvibra.learning.modes import Architecture
from lvibra.learning.neural.dqn import NeuralConfig, NeuralProgress
from lvibra.learning.neural.neural_policy import (
    NeuralPolicy,
    save_neural_policy,
    size_name,
    workplace_digest,
)
from lvibra.learning.run_control import (
    run_chunks,
    start_run,
)
from lvibra.learning.solvers.closed_form import Distances, optimal_time
from lvibra.learning.tabular.checkpoint import checkpoint_path, output_lock
from lvibra.motion.model import MotionModel

EVAL_TABLES = 200
"""Held-out start tables per grid size for the learning curve (every cell P, T, PT or * alike)."""
EVAL_SEED = 1_000_003
"""Seed of the held-out tables (apart from any training seed)."""


def parse_sizes(text: str) -> tuple[tuple[int, int], ...]:
    """``"2x2,3x3"`` -> ((2, 2), (3, 3)); ParameterError naming ``sizes`` otherwise."""
    out = []
    for part in text.split(","):
        rows, sep, cols = part.strip().lower().partition("x")
        if not sep or not rows.isdigit() or not cols.isdigit() or not (1 <= int(rows) <= 8 and 1 <= int(cols) <= 8):
            raise ParameterError("sizes", f"= {text!r}: each size is ROWSxCOLS with 1 to 8 of each, e.g. 2x2,3x3,4x4")
        out.append((int(rows), int(cols)))
    if len(set(out)) != len(out):
        raise ParameterError("sizes", f"= {text!r} names a size twice")
    return tuple(out)


def held_out_tables(n_cells: int, count: int = EVAL_TABLES, seed: int = EVAL_SEED) -> np.ndarray:
    """(count, n_cells) seeded random tables, every cell uniform over *, P, T, PT, each with a
    piece (a table without one gets a P in its first cell)."""
    cells = np.random.default_rng([seed, n_cells]).integers(0, 4, (count, n_cells))
    cells[~np.isin(cells, [Content.PIECE, Content.PIECE_TRASH]).any(axis=1), 0] = Content.PIECE
    return cells


@dataclass(frozen=True, eq=False)
class NeuralTarget:
    """What a compact-learner run learns on: one motion model per grid size of one cell."""

    spec: CellSpec
    models: tuple[MotionModel, ...]

    @property
    def sizes(self) -> tuple[str, ...]:
        """``("2x2", "3x3", ...)``."""
        return tuple(size_name(m.rows, m.cols) for m in self.models)

    def arrays(self) -> Any:
        """The padded duration arrays of every size (jax_cell.CellArrays)."""
        from lvibra.learning.neural import jax_cell

        return jax_cell.cell_arrays([m.layout for m in self.models], [ActionTimes.of(m) for m in self.models])

    def held_out(self) -> tuple[list[Any], list[np.ndarray]]:
        """Per size: the held-out start states (padded, arm at home) and their optimal times [s]."""
        import jax.numpy as jnp

        from lvibra.learning.neural.jax_cell import CellState

        n_max = max(m.layout.n_cells for m in self.models)
        states, optima = [], []
        for k, model in enumerate(self.models):
            times = ActionTimes.of(model)
            cells = held_out_tables(model.layout.n_cells)
            optima.append(optimal_time(times, Distances.of(model.layout, times), np.zeros(len(cells), int), cells))
            padded = np.zeros((len(cells), n_max), np.int32)
            padded[:, : cells.shape[1]] = cells
            states.append(CellState(jnp.full(len(cells), k, jnp.int32), jnp.zeros(len(cells), jnp.int32),
                                    jnp.asarray(padded)))
        return states, optima


def neural_target(spec: CellSpec, sizes: Sequence[tuple[int, int]], build: Callable[[CellSpec], MotionModel],
                  architecture: Architecture | str = Architecture.CELLS) -> NeuralTarget:
    """The target of a run on ``sizes`` of ``spec`` (``build`` makes each size's motion model)."""
    if Architecture(architecture) is Architecture.MLP and len(sizes) != 1:
        raise ParameterError("sizes", f"= {','.join(size_name(*s) for s in sizes)}: the paper's MLP learns one grid "
                             "size; give one, or use the cells network")
    return NeuralTarget(spec, tuple(build(spec.with_grid(r, c)) for r, c in sizes))


def train_neural(target: NeuralTarget, config: NeuralConfig, output: Path | str, resume: bool = False,
                 progress: Callable[[NeuralProgress], None] | None = None,
                 checkpoint_every: float = 30.0) -> NeuralPolicy:
    """Train, checkpointing next to ``output``; write the policy file to ``output``."""
    output = check_writable(output)
    with output_lock(output):
        return _train_locked(target, config, output, resume, progress, checkpoint_every)


def _train_locked(target: NeuralTarget, config: NeuralConfig, output: Path, resume: bool,
                  progress: Callable[[NeuralProgress], None] | None, checkpoint_every: float) -> NeuralPolicy:
    from lvibra.learning.neural.neural_dqn import init_runner, make_chunk, make_evaluate

    ckpt = checkpoint_path(output)
    identity = {"cell": target.spec.name, "workplace_digest": workplace_digest(target.spec),
                "sizes": list(target.sizes), "config": config.to_dict(), "lvibra_version": __version__}
    arrays = target.arrays()
    runner, curve = start_run(identity, ckpt, resume, lambda: init_runner(config, arrays),
                              {"steps": [], "mean": [], "worst": [], "finished": []})
    chunk, evaluate = make_chunk(config, arrays.n_max), make_evaluate(config, arrays.n_max)
    states, optima = target.held_out()

    def evaluated(runner: Any, steps: int) -> None:
        _evaluate_into(curve, steps, lambda p, s: evaluate(p, s, arrays), runner.params, states, optima)

    def report(runner: Any, steps: int) -> None:
        assert progress is not None
        progress(NeuralProgress(steps, config.chunks * config.chunk * config.envs,
                                float(np.mean(curve["finished"][-1])) if curve["finished"] else 0.0,
                                dict(zip(target.sizes, curve["mean"][-1])) if curve["mean"] else {}))

    runner = run_chunks(runner, config, lambda r: chunk(r, arrays), evaluated, report if progress else None, ckpt,
                        identity, curve, checkpoint_every, "environment steps")
    import jax

    policy = NeuralPolicy(target.spec.name, workplace_digest(target.spec), target.sizes,
                          max(m.layout.n_cells for m in target.models), config,
                          jax.tree.map(np.asarray, runner.params),
                          {k: np.asarray(v, dtype=np.int64 if k == "steps" else np.float64) for k, v in curve.items()},
                          __version__)
    save_neural_policy(output, policy)
    ckpt.unlink(missing_ok=True)
    return policy


def _evaluate_into(curve: dict[str, list[Any]], steps: int, evaluate: Any, params: Any, states: list[Any],
                   optima: list[np.ndarray]) -> None:
    """Greedy play on the held-out tables: one row of the learning curve."""
    means, worsts, finished = [], [], []
    for state, optimum in zip(states, optima):
        seconds, ended = evaluate(params, state)
        ratio = np.where(np.asarray(ended), np.asarray(seconds, dtype=np.float64) / optimum, np.nan)
        means.append(float(np.nanmean(ratio)) if np.isfinite(ratio).any() else float("nan"))
        worsts.append(float(np.nanmax(ratio)) if np.isfinite(ratio).any() else float("nan"))
        finished.append(float(np.mean(np.asarray(ended))))
    curve["steps"].append(steps)
    curve["mean"].append(means)
    curve["worst"].append(worsts)
    curve["finished"].append(finished)
