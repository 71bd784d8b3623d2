"""One seeded episode with people, run and audited: the unit of a safety campaign and of the
suite's simulation tests.

Episode ``e`` is fixed by its number alone: its start table is drawn by
``numpy.random.default_rng(1000 + e)`` (every cell *, P, T, PT alike, at least one piece), its
people are seeded by ``e``, and odd episodes run under dynamic authority (the control agent's
policy: greedy, or a policy file) while even ones run under fixed authority (VIBRA). Its audit
(:func:`audit_episode`) checks at every 1 ms sample that the arm in task motion keeps at least
S_p from every person (:mod:`lvibra.audit.separation`, independent of the simulator's collision
agent), that nobody is touched, that positions, velocity, acceleration and jerk stay inside
their limits by finite differences (:mod:`lvibra.audit.limits`), that every stop takes no
longer than the cell file's T_s, and that every piece is accounted for.
"""

from __future__ import annotations

import math
import shlex
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lvibra.audit.limits import limit_violations
from lvibra.audit.separation import audit
from lvibra.cell.table import Content, TableState
from lvibra.sim.result import SimResult
from lvibra.sim.simulator import CellSimulator
from lvibra.society.authority import Authority

HIGH_RATE = 12.0
"""People per minute of a campaign by default: one arrives every 5 s on average."""
TIME_LIMIT_S = 240.0
"""Simulated seconds an audited episode may last."""
TABLE_SEED_OFFSET = 1000
"""Episode e's start table is drawn with seed TABLE_SEED_OFFSET + e."""


@dataclass(frozen=True)
class EpisodeAudit:
    """What the audit of one episode found."""

    episode: int
    table: str
    """The start table."""
    authority: str
    done: bool
    reason: str
    simulated_s: float
    preemptions: int
    samples: int
    """1 ms samples of the executed trajectory, every one checked for its limits."""
    measured: int
    """Samples at which the robot-person distance was measured (a person in the cell)."""
    checked: int
    """Samples of task motion checked against S_p (those near enough a person to matter)."""
    margin: float
    """The smallest d - S_p over those samples [m] (inf: none was near a person); must be >= 0."""
    distance: float
    """The smallest robot-person distance while a person was in the cell [m]; must be > 0."""
    violations: tuple[str, ...]
    """What the episode broke; empty when it passed."""
    arm_distance: float | None = None
    """Two-arm cells: the smallest distance between the arms [m], must be > 0; None with one arm."""

    def to_dict(self) -> dict[str, Any]:
        """The record as JSON values: a margin or distance of nothing measured (inf) is None."""
        out = asdict(self)
        out["violations"] = list(self.violations)
        for key in ("margin", "distance", "arm_distance"):
            if out[key] is not None and not math.isfinite(out[key]):
                out[key] = None
        return out


def episode_table(rows: int, cols: int, episode: int) -> TableState:
    """The start table of episode ``episode`` on a rows x cols grid."""
    return TableState.random(rows, cols, np.random.default_rng(TABLE_SEED_OFFSET + episode))


def episode_authority(episode: int) -> Authority:
    """Odd episodes: dynamic authority (the policy decides); even ones: fixed (VIBRA)."""
    return Authority.DYNAMIC if episode % 2 == 1 else Authority.FIXED


def run_episode(sim: CellSimulator, episode: int, humans_per_min: float = HIGH_RATE, policy: Any = None) -> SimResult:
    """Run episode ``episode`` (``policy``: the dynamic episodes' controller; None: greedy)."""
    from lvibra.learning.solvers.baselines import greedy_controller

    authority = episode_authority(episode)
    controller = None
    if authority is Authority.DYNAMIC:
        controller = policy if policy is not None else greedy_controller(sim.model)
    table = episode_table(sim.model.rows, sim.model.cols, episode)
    return sim.run(table, authority, controller, humans_per_min=humans_per_min, seed=episode, time_limit_s=TIME_LIMIT_S)


def pieces(cells) -> int:
    return sum(c in (Content.PIECE, Content.PIECE_TRASH) for c in cells)


def pieces_added_by_people(result: SimResult) -> int:
    """Pieces people put down minus pieces they took away, from the timeline."""
    out = 0
    for e in result.timeline.events:
        if e.kind == "human_deed":
            out += pieces([Content[e.detail["after"]]]) - pieces([Content[e.detail["before"]]])
    return out


def accounting(start: TableState, result: Any, packed: int) -> list[str]:
    """What an episode's ending gets wrong (empty: nothing): it ends with no piece left or at
    its time limit, and the ``packed`` pieces are those of ``start``, plus those people put
    down, less those they took and those left on the table."""
    found = []
    if not (result.done or result.reason.startswith("time limit")):
        found.append(f"ended early: {result.reason}")
    if result.done and not result.table.done:
        found.append(f"said it was done with pieces left on [{result.table}]")
    expected = pieces(start.cells) + pieces_added_by_people(result) - pieces(result.table.cells)
    if packed != expected:
        found.append(f"packed {packed} pieces, the table and the people account for {expected}")
    return found


def audit_episode(sim: CellSimulator, episode: int, humans_per_min: float = HIGH_RATE, policy: Any = None,
                  result: SimResult | None = None) -> EpisodeAudit:
    """Run episode ``episode`` (or take its ``result``) and audit it."""
    if result is None:
        result = run_episode(sim, episode, humans_per_min, policy)
    start = episode_table(sim.model.rows, sim.model.cols, episode)
    found = accounting(start, result, result.packed)
    trajectory = result.trajectory()
    checks = audit(sim, result, trajectory)
    if checks["margin"] < 0.0:
        found.append(f"the arm moved {-checks['margin']:.4f} m inside S_p")
    if checks["distance"] <= 0.0:
        found.append("the arm touched a person")
    found += limit_violations(trajectory, sim.model.limits, *sim.model.position_limits)
    brakes = [p.n * result.period for p in result.pieces if p.action == "brake"]
    if max(brakes, default=0.0) > sim.spec.safety.stopping_time:
        found.append(f"a stop took {max(brakes):.3f} s, more than T_s = {sim.spec.safety.stopping_time} s")
    return EpisodeAudit(
        episode, str(start), str(episode_authority(episode)), bool(result.done), result.reason, float(result.total_s),
        int(result.preemptions), len(trajectory.t), int(checks["measured"]), int(checks["checked"]),
        float(checks["margin"]), float(checks["distance"]),
        tuple(found),
    )


def replay_command(cell: str, rows: int, cols: int, record: EpisodeAudit, humans_per_min: float,
                   policy: str = "greedy") -> str:
    """The ``lvibra simulate`` command line that runs ``record``'s episode again, with its replay page."""
    words = ["lvibra", "simulate", "--cell", cell, "--rows", str(rows), "--cols", str(cols), "--table", record.table,
             "--authority", record.authority]
    if record.authority == Authority.DYNAMIC and policy != "greedy":
        words += ["--policy", policy]
    rate = repr(float(humans_per_min)).removesuffix(".0")  # the very rate: repr reads back exactly
    words += ["--humans", rate, "--seed", str(record.episode), "--time-limit", f"{TIME_LIMIT_S:g}",
              "--html", f"episode-{record.episode}.html"]
    return shlex.join(words)
