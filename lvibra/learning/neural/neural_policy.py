"""Neural policy files, and the neural policy as a controller for any grid it supports.

A file is one deterministic npz, written and read through :mod:`lvibra.learning.policy`: ``meta`` (JSON: the format, the learner, the cell it was
learned on and the digest of its workplace, the grid sizes it learned, the run's options), the
network's parameters (one array per leaf, named by its path) and the learning curve. The same
run writes the same bytes.

The network reads a grid through its durations, so a policy is checked against the
*workplace* (the robot, its limits, table, motions, pack and clean: everything of the cell but
its name and its grid) and serves every grid size its architecture supports: any size for
``cells``, the one it learned for ``mlp``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.cell.layout import Layout
from lvibra.cell.spec import CellSpec, motion_digest
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, PolicyFileError
from lvibra.learning.mdp import ActionTimes
from lvibra.learning.modes import Architecture
from lvibra.learning.neural.dqn import NeuralConfig, param_arrays, params_fit, params_of
from lvibra.learning.policy_file import NEURAL_FORMAT, read_npz, write_policy_file
from lvibra.motion.model import MotionModel

FORMAT = NEURAL_FORMAT


def workplace_digest(spec: CellSpec) -> str:
    """SHA-256 of everything of a cell a neural policy depends on: its motion digest without
    the cell's name and grid (a network reads each grid through its durations)."""
    data = {k: v for k, v in spec.to_dict().items() if k not in ("name", "grid")}
    return motion_digest(data)


def size_name(rows: int, cols: int) -> str:
    """``"3x3"``."""
    return f"{rows}x{cols}"


@dataclass(frozen=True, eq=False)
class NeuralPolicy:
    """A learned Q-network and what it was learned for."""

    cell: str
    workplace: str
    """:func:`workplace_digest` of the cell it was learned on."""
    sizes: tuple[str, ...]
    """The grid sizes it learned (``"4x4"``, ...)."""
    n_max: int
    """Cells of the largest grid it learned (the width of an MLP's input)."""
    config: NeuralConfig
    params: Any = field(repr=False)
    """The flax parameters (a nested dict of arrays)."""
    curve: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    """The learning curve: ``steps`` (C,), and ``mean``, ``worst``, ``finished`` (C, sizes):
    greedy task time over the optimum on held-out tables of each size."""
    lvibra_version: str = ""

    @property
    def architecture(self) -> Architecture:
        """Which network it is."""
        return self.config.architecture

    @property
    def n_parameters(self) -> int:
        """How many values it learned."""
        import jax

        return int(sum(np.size(leaf) for leaf in jax.tree.leaves(self.params)))

    def check_cell(self, spec: CellSpec) -> None:
        """PolicyFileError unless the policy serves cell ``spec`` (its workplace and grid)."""
        if workplace_digest(spec) != self.workplace:
            raise PolicyFileError(
                f"the neural policy was learned for the workplace of cell {self.cell!r} (digest {self.workplace[:12]}); "
                f"cell {spec.name!r} differs in its robot, limits, table or motions: train one for it")
        grid = size_name(spec.grid.rows, spec.grid.cols)
        if self.architecture is Architecture.MLP and spec.n_cells != self.n_max:
            raise PolicyFileError(f"the neural policy is the paper's MLP learned on {', '.join(self.sizes)} and takes that "
                                  f"grid only, not {grid}; use a 'cells' policy for other sizes")

    def controller(self, model: MotionModel) -> NeuralController:
        """The policy acting on ``model``'s grid (its durations are what the network reads)."""
        return NeuralController(self, model)


class NeuralController:
    """``controller(location, table) -> action`` in the Layout's encoding, one jitted forward
    pass per decision.

    It never takes the arm back to a cell it has been over since the table last changed, unless
    nothing else is offered: that would return the task to a state it was in, which is never
    optimal (every action takes time and the cell is deterministic), and a greedy network that
    does it once does it forever. The table only loses content, so a changed table starts a
    fresh memory (a new task, or a person who changed it, starts one too).
    """

    def __init__(self, policy: NeuralPolicy, model: MotionModel) -> None:
        import jax
        import jax.numpy as jnp

        from lvibra.learning.neural import jax_cell
        from lvibra.learning.neural.dqn import masked_argmax
        from lvibra.learning.neural.neural_net import network, q_values

        self.policy, self.layout = policy, model.layout
        width = policy.n_max if policy.architecture is Architecture.MLP else model.layout.n_cells
        if model.layout.n_cells > width:
            raise PolicyFileError(f"the neural policy takes {width} cells, the grid has {model.layout.n_cells}")
        self.n_max = width
        arrays = jax_cell.cell_arrays([model.layout], [ActionTimes.of(model)], width)
        net = network(policy.architecture, width, policy.config.hidden)
        params = jax.tree.map(jnp.asarray, policy.params)

        def decide(location: Any, cells: Any, been: Any) -> Any:
            state = jax_cell.CellState(jnp.int32(0), location, cells)
            offered = jax_cell.offered_mask(arrays, state)
            fresh = offered & ~jnp.concatenate([been, jnp.zeros(2, bool)])
            return masked_argmax(q_values(net, params, arrays, state), jnp.where(fresh.any(), fresh, offered))

        self._decide = jax.jit(decide)
        self._table: TableState | None = None
        self._been = np.zeros(width, dtype=bool)
        self._padded_location = lambda loc: jax_cell.padded_location(self.layout, loc, width)
        self._layout_action = lambda a: jax_cell.layout_action(self.layout, a, width)

    def act(self, location: int, table: TableState) -> int:
        """The greedy action with the arm at ``location`` over ``table`` (see the class
        docstring for the cells it does not go back to)."""
        if table != self._table:
            self._table, self._been = table, np.zeros(self.n_max, dtype=bool)
        here = self.layout.cell_at(location)
        if here >= 0:
            self._been[here] = True
        cells = np.zeros(self.n_max, dtype=np.int32)
        cells[: self.layout.n_cells] = [int(c) for c in table.cells]
        padded = int(self._decide(np.int32(self._padded_location(location)), cells, self._been.copy()))
        return self._layout_action(padded)  # type: ignore[no-any-return]

    __call__ = act


def save_neural_policy(path: Path | str, policy: NeuralPolicy) -> None:
    """Write ``policy`` to ``path`` atomically (the same bytes for the same policy)."""
    meta = {"format": FORMAT, "learner": "neural", "cell": policy.cell, "workplace_digest": policy.workplace,
            "sizes": list(policy.sizes), "n_max": policy.n_max, "config": policy.config.to_dict(),
            "lvibra_version": policy.lvibra_version}
    curve = {f"curve/{k}": np.asarray(v) for k, v in policy.curve.items()}
    write_policy_file(path, meta, {**param_arrays(policy.params), **curve})


def is_neural_policy(arrays: dict[str, np.ndarray]) -> bool:
    """Whether the arrays of an npz are a neural policy file's."""
    try:
        return bool(json.loads(str(arrays["meta"])).get("format") == FORMAT)
    except (KeyError, ValueError, AttributeError):
        return False


def load_neural_policy(path: Path | str) -> NeuralPolicy:
    """Read a neural policy file; PolicyFileError when it is damaged or not one."""
    return neural_policy_of(read_npz(path, "policy file"), path)


def neural_policy_of(arrays: dict[str, np.ndarray], path: Path | str) -> NeuralPolicy:
    """The neural policy held by the arrays of the npz at ``path`` (PolicyFileError naming it)."""
    def damaged(what: str) -> PolicyFileError:
        return PolicyFileError(f"policy file {str(path)!r} is not a usable neural policy ({what}); train it again")

    if not is_neural_policy(arrays):
        raise damaged(f"its meta does not say format {FORMAT!r}")
    meta = json.loads(str(arrays["meta"]))
    try:
        config = NeuralConfig(**meta["config"])
        sizes, n_max = tuple(str(s) for s in meta["sizes"]), int(meta["n_max"])
        cell, workplace, version = str(meta["cell"]), str(meta["workplace_digest"]), str(meta["lvibra_version"])
    except (KeyError, TypeError, ValueError, LvibraError) as exc:
        raise damaged(f"its metadata: {exc}") from None
    try:
        params = params_of(arrays)
    except ValueError as exc:
        raise damaged(str(exc)) from None
    policy = NeuralPolicy(cell, workplace, sizes, n_max, config, params,
                          {k[len("curve/"):]: v for k, v in arrays.items() if k.startswith("curve/")}, version)
    _check_shapes(policy, damaged)
    return policy


def _check_shapes(policy: NeuralPolicy, damaged: Any) -> None:
    """The parameters must be exactly what the recorded network takes."""
    import jax
    import jax.numpy as jnp

    from lvibra.learning.neural.jax_cell import CellState, cell_arrays
    from lvibra.learning.neural.neural_net import empty_cells, features, network

    layout = Layout(1, policy.n_max)
    zeros = np.zeros(policy.n_max)
    times = ActionTimes(np.zeros((layout.n_locations, policy.n_max)), zeros, zeros, zeros)
    arrays = cell_arrays([layout], [times])
    net = network(policy.architecture, policy.n_max, policy.config.hidden)
    state = CellState(jnp.int32(0), jnp.int32(0), empty_cells(policy.n_max))
    want = jax.eval_shape(lambda: net.init(jax.random.PRNGKey(0), *features(arrays, state)))
    if not params_fit(want, policy.params):
        raise damaged(f"its parameters do not fit a {policy.architecture.value} network of width {policy.config.hidden}")
