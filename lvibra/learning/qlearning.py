"""Tabular Q-learning as the paper states it (section 4), in two implementations.

* :func:`run_reference` is the readable one: one episode at a time, one update at a time.
* :func:`run_batched` is the same algorithm over a batch of parallel episodes sharing one
  Q-table, in numpy. All episodes of a batch read the table, then write it: two episodes that
  update the same (s, a) in one batch see the same deterministic target, so their updates are
  applied as the exact sequential result of k updates: ``T - (T - Q) (v + 1) / (v + k + 1)``
  with ``alpha = 1/(1 + visits)``, ``T - (T - Q) (1 - alpha)^k`` with a constant alpha.

Both: the paper's ``alpha = 1/(1 + visits(s, a))`` counting the current visit (or a constant
alpha); epsilon-greedy with epsilon = 0.2 at episode 0, multiplied by 0.99 every
``epsilon_decay_every`` episodes; bootstrap only on non-terminal next states; invalid actions
are never chosen; argmax ties go to the lowest action index. Training
state (Q, visits, generator, episodes in flight, the learning curve) is a :class:`TrainState`
that checkpoints atomically and resumes to the same result as an uninterrupted run.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from lvibra.errors import LvibraError, StopRequested
from lvibra.learning.mdp import CellMDP


@dataclass(frozen=True)
class QConfig:
    """Options of a Q-learning run (each docstring is the CLI help)."""

    episodes: int = 20_000
    """Training episodes."""
    alpha: float = 0.0
    """Learning rate: 0 means the paper's alpha = 1/(1 + visits(s, a)); a value in (0, 1] is a
    constant rate (1 is the deterministic Q-learning rule of Mitchell 1997, ch. 13)."""
    gamma: float = 1.0
    """Discount factor: 1.0 makes the return minus the task time (time reward); the paper's
    Table 1 implies 0.9."""
    q_init: str = "zero"
    """Initial Q-values: "zero", or "bound" (time reward): minus a lower bound of the time
    still needed (CellMDP.remaining_bound). Both are optimistic, so the greedy choice keeps
    trying what it has not yet tried."""
    epsilon: float = 0.2
    """Exploration rate at the first episode (the paper: 20% of actions)."""
    epsilon_decay: float = 0.99
    """Factor applied to the exploration rate every ``epsilon_decay_every`` episodes (the
    paper: 0.99)."""
    epsilon_decay_every: int = 1
    """Episodes between two decays of the exploration rate."""
    max_steps: int = 0
    """Step limit of an episode; 0 means 10 per cell plus 10."""
    seed: int = 0
    """Seed of the generator that draws start tables and exploration."""
    envs: int = 1
    """Parallel episodes sharing the Q-table; 1 runs the plain reference loop."""
    curriculum: float = 0.0
    """Fraction of the episodes over which the most pieces a random start table may hold grows
    from 1 to all cells, so values are learned from the nearly finished tasks up (0: every
    start table is drawn from all tables with a piece from the first episode on)."""
    random_location: bool = False
    """Start each episode with the arm at a random location (else at the MDP's start)."""
    start_table: str = ""
    """Start every episode from this table (e.g. "PT,T;P,*"); empty draws a random table with
    at least one piece."""
    checkpoint_every: float = 30.0
    """Seconds between checkpoints (taken at episode-batch boundaries)."""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise LvibraError(f"episodes = {self.episodes} must be >= 1")
        if not 0.0 <= self.gamma <= 1.0:
            raise LvibraError(f"gamma = {self.gamma} must be in [0, 1]")
        if not 0.0 <= self.alpha <= 1.0:
            raise LvibraError(f"alpha = {self.alpha} must be 0 (the paper's 1/(1 + visits)) or in (0, 1]")
        if not 0.0 <= self.epsilon <= 1.0:
            raise LvibraError(f"epsilon = {self.epsilon} must be in [0, 1]")
        if not 0.0 < self.epsilon_decay <= 1.0:
            raise LvibraError(f"epsilon_decay = {self.epsilon_decay} must be in (0, 1]")
        if self.q_init not in ("zero", "bound"):
            raise LvibraError(f"q_init = {self.q_init!r} is unknown; use 'zero' or 'bound'")
        if self.epsilon_decay_every < 1:
            raise LvibraError(f"epsilon_decay_every = {self.epsilon_decay_every} must be >= 1")
        if self.max_steps < 0:
            raise LvibraError(f"max_steps = {self.max_steps} must be >= 0")
        if not 0.0 <= self.curriculum <= 1.0:
            raise LvibraError(f"curriculum = {self.curriculum} must be in [0, 1]")
        if self.envs < 1:
            raise LvibraError(f"envs = {self.envs} must be >= 1")

    def steps_limit(self, n_cells: int) -> int:
        """The step limit in force."""
        return self.max_steps or 10 * n_cells + 10


@dataclass
class TrainState:
    """Everything a run needs to continue exactly where it stopped."""

    q: np.ndarray
    visits: np.ndarray
    """Visits of each (s, a): counted by the reference loop, and by the batched trainer for the
    paper's alpha, the only rule that reads them."""
    rng: np.random.Generator
    started: int = 0
    """Episodes started so far."""
    updates: int = 0
    """Q-updates so far."""
    # Episodes in flight (batched trainer): state, steps taken, return, episode id; -1 idle.
    env_state: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    env_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    env_return: np.ndarray = field(default_factory=lambda: np.zeros(0))
    env_episode: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    env_start: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    # Learning curve: per recorded episode (every k-th, see curve_stride), its id, return,
    # whether it finished the task, and its start state.
    curve_episode: list[np.ndarray] = field(default_factory=list)
    curve_return: list[np.ndarray] = field(default_factory=list)
    curve_done: list[np.ndarray] = field(default_factory=list)
    curve_start: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def fresh(cls, mdp: CellMDP, config: QConfig) -> TrainState:
        """Initial Q (``config.q_init``) on valid actions, -inf on invalid ones; no visits."""
        start = np.zeros(mdp.n_states)
        if config.q_init == "bound":
            start = -mdp.remaining_bound()
        q = np.where(mdp.valid, start[:, None], -np.inf)
        return cls(q, np.zeros(q.shape, dtype=np.int32), np.random.default_rng(config.seed))

    @property
    def finished(self) -> int:
        """Episodes finished so far."""
        idle = int(np.sum(self.env_episode < 0)) if len(self.env_episode) else 0
        running = len(self.env_episode) - idle
        return self.started - running

    def curve(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(episode id, return, done) of every finished episode, ordered by episode id."""
        e, r, d, _ = self.curve_with_starts()
        return e, r, d

    def curve_with_starts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(episode id, return, done, start state) of every finished episode, by episode id."""
        if not self.curve_episode:
            z = np.zeros(0, dtype=np.int64)
            return z, np.zeros(0), np.zeros(0, dtype=bool), z
        e = np.concatenate(self.curve_episode)
        order = np.argsort(e, kind="stable")
        return (e[order], np.concatenate(self.curve_return)[order],
                np.concatenate(self.curve_done)[order], np.concatenate(self.curve_start)[order])

    def arrays(self) -> dict[str, np.ndarray]:
        """The state as named arrays (for a checkpoint file)."""
        e, r, d, st = self.curve_with_starts()
        return {
            "q": self.q, "visits": self.visits,
            "rng": np.array(json.dumps(self.rng.bit_generator.state)),
            "counters": np.array([self.started, self.updates], dtype=np.int64),
            "env_state": self.env_state, "env_steps": self.env_steps,
            "env_return": self.env_return, "env_episode": self.env_episode, "env_start": self.env_start,
            "curve_episode": e, "curve_return": r, "curve_done": d, "curve_start": st,
        }

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> TrainState:
        """Inverse of :meth:`arrays`."""
        rng = np.random.default_rng()
        rng.bit_generator.state = json.loads(str(a["rng"]))
        state = cls(a["q"].copy(), a["visits"].copy(), rng, int(a["counters"][0]), int(a["counters"][1]),
                    a["env_state"].copy(), a["env_steps"].copy(), a["env_return"].copy(), a["env_episode"].copy(),
                    a["env_start"].copy())
        if len(a["curve_episode"]):
            state.curve_episode = [a["curve_episode"].copy()]
            state.curve_return = [a["curve_return"].copy()]
            state.curve_done = [a["curve_done"].copy()]
            state.curve_start = [a["curve_start"].copy()]
        return state


class StartSampler:
    """Draws episode start states: a random table with a piece (or the given one), the arm at
    the MDP's start location (or a random location)."""

    def __init__(self, mdp: CellMDP, config: QConfig) -> None:
        from lvibra.cell.table import TableState

        self.mdp = mdp
        self.config = config
        if config.start_table:
            table = TableState.parse(config.start_table, mdp.rows, mdp.cols)
            pool = np.array([mdp.config_index(table)], dtype=np.int64)
        else:
            pool = np.flatnonzero(~mdp.terminal[: mdp.n_configs])
        if len(pool) == 0:
            raise LvibraError("no start table with a piece to learn from")
        d = mdp.digits[pool]
        pieces = ((d == 1) | (d == 3)).sum(axis=1)
        order = np.argsort(pieces, kind="stable")
        self.pool = pool[order]
        # up_to[k]: how many pool tables hold at most k pieces.
        self.up_to = np.searchsorted(pieces[order], np.arange(mdp.n_cells + 1), side="right")

    def draw(self, rng: np.random.Generator, episodes: np.ndarray) -> np.ndarray:
        """Start states of the episodes with these ids."""
        count = len(episodes)
        size = np.full(count, len(self.pool))
        c = self.config
        if c.curriculum and len(self.pool) > 1:
            ramp = np.minimum(1.0, episodes / (c.curriculum * c.episodes))
            most = 1 + np.floor(ramp * (self.mdp.n_cells - 1) + 1e-9).astype(np.int64)
            size = np.maximum(self.up_to[np.minimum(most, self.mdp.n_cells)], 1)
        m = self.pool[(rng.random(count) * size).astype(np.int64)]
        if c.random_location:
            loc = rng.integers(self.mdp.n_locations, size=count)
        else:
            loc = np.full(count, self.mdp.start_location)
        return loc * self.mdp.n_configs + m


Progress = Callable[[TrainState], None]


def run_reference(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState,
    progress: Progress | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    on_update: Callable[[TrainState, int, int], None] | None = None,
) -> TrainState:
    """Plain Q-learning, one episode and one update at a time, until ``config.episodes``."""
    q, visits, rng = state.q, state.visits, state.rng
    sampler = StartSampler(mdp, config)
    limit = config.steps_limit(mdp.n_cells)
    gamma = config.gamma

    every = curve_stride(config)

    def update(s: int, a: int) -> None:
        """The Q-learning rule of section 4 for one step from state s with action a."""
        s_next = int(mdp.next_state[s, a])
        r = float(mdp.reward[s, a])
        target = r if mdp.terminal[s_next] else r + gamma * float(np.max(q[s_next]))
        visits[s, a] += 1
        alpha = config.alpha or 1.0 / (1 + visits[s, a])
        q[s, a] += alpha * (target - q[s, a])
        state.updates += 1
        if on_update is not None:
            on_update(state, s, a)

    while state.started < config.episodes:
        if should_stop():
            raise StopRequested
        episode = state.started
        state.started += 1
        epsilon = config.epsilon * config.epsilon_decay ** (episode // config.epsilon_decay_every)
        s = start = int(sampler.draw(rng, np.array([episode]))[0])
        total = 0.0
        for _ in range(limit):
            # Choose: explore with probability epsilon among the valid actions, else greedy.
            if rng.random() < epsilon:
                choices = np.flatnonzero(mdp.valid[s])
                a = int(choices[int(rng.random() * len(choices))])
            else:
                a = int(np.argmax(q[s]))
            # Act and learn from the step.
            s_next = int(mdp.next_state[s, a])
            r = float(mdp.reward[s, a])
            update(s, a)
            total += r
            s = s_next
            if mdp.terminal[s]:
                break
        if episode % every == 0:
            state.curve_episode.append(np.array([episode]))
            state.curve_return.append(np.array([total]))
            state.curve_done.append(np.array([bool(mdp.terminal[s])]))
            state.curve_start.append(np.array([start]))
        if progress is not None and state.started % 100 == 0:
            progress(state)
    _compact(state)
    return state


def run_batched(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState,
    progress: Progress | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> TrainState:
    """The same Q-learning over ``config.envs`` parallel episodes sharing one table."""
    q, visits, rng = state.q, state.visits, state.rng
    sampler = StartSampler(mdp, config)
    limit = config.steps_limit(mdp.n_cells)
    gamma = config.gamma
    A = mdp.n_actions
    q_flat, visits_flat = q.reshape(-1), visits.reshape(-1)
    every = curve_stride(config)
    valid_count = mdp.valid.sum(axis=1)
    valid_cumsum = np.cumsum(mdp.valid, axis=1, dtype=np.int8)
    # max_a Q(s, a) of every state, kept in step with Q: a target reads one number instead of
    # a row of the table (on a large table the random row reads are what costs).
    v = np.max(q, axis=1)

    def update(s: np.ndarray, a: np.ndarray) -> None:
        """The rule of section 4 for a batch of steps; the steps that share an (s, a) share
        its target and are applied as that many sequential updates."""
        s_next = mdp.next_state[s, a]
        target = mdp.reward[s, a] + gamma * np.where(mdp.terminal[s_next], 0.0, v[s_next])
        flat = s * A + a
        state.updates += len(s)
        if config.alpha == 1.0:
            # Every update of a pair sets it to its (shared) target: no need to group them.
            # A constant alpha needs no visit counts, so none are kept.
            q_flat[flat] = target
            v[s] = np.max(q[s], axis=1)
            return
        unique, first, counts = np.unique(flat, return_index=True, return_counts=True)
        t = target[first]
        v0 = visits_flat[unique]
        if config.alpha:
            keep = (1.0 - config.alpha) ** counts
        else:
            keep = (v0 + 1) / (v0 + counts + 1)
        q_flat[unique] = t - (t - q_flat[unique]) * keep
        visits_flat[unique] = v0 + counts
        v[s] = np.max(q[s], axis=1)

    if len(state.env_state) == 0:  # fresh: start the first batch of episodes
        n = min(config.envs, config.episodes)
        state.env_state = sampler.draw(rng, np.arange(n))
        state.env_start = state.env_state.copy()
        state.env_steps = np.zeros(n, dtype=np.int64)
        state.env_return = np.zeros(n)
        state.env_episode = np.arange(n, dtype=np.int64)
        state.started = n
    iteration = 0
    everyone = np.arange(len(state.env_state))
    all_live = bool(np.all(state.env_episode >= 0))
    while all_live or np.any(state.env_episode >= 0):
        iteration += 1
        if iteration % 256 == 0:
            if progress is not None:
                progress(state)
            if should_stop():
                raise StopRequested
        live = everyone if all_live else np.flatnonzero(state.env_episode >= 0)
        s = state.env_state[live]
        epsilon = config.epsilon * config.epsilon_decay ** (state.env_episode[live] // config.epsilon_decay_every)
        explore = rng.random(len(live)) < epsilon
        a = np.argmax(q[s], axis=1)
        if explore.any():
            se = s[explore]
            k = (rng.random(len(se)) * valid_count[se]).astype(np.int64)
            a[explore] = np.argmax(valid_cumsum[se] > k[:, None], axis=1)
        s_next = mdp.next_state[s, a]
        r = mdp.reward[s, a]
        done = mdp.terminal[s_next]
        update(s, a)

        state.env_state[live] = s_next
        state.env_steps[live] += 1
        state.env_return[live] += r
        ended = done | (state.env_steps[live] >= limit)
        if ended.any():
            idx = live[ended]
            keep = state.env_episode[idx] % every == 0
            state.curve_episode.append(state.env_episode[idx][keep])
            state.curve_return.append(state.env_return[idx][keep])
            state.curve_done.append(done[ended][keep])
            state.curve_start.append(state.env_start[idx][keep])
            remaining = config.episodes - state.started
            restart = idx[:remaining]
            stop = idx[remaining:]
            state.env_episode[stop] = -1
            all_live = all_live and len(stop) == 0
            if len(restart):
                ids = np.arange(state.started, state.started + len(restart))
                state.env_state[restart] = sampler.draw(rng, ids)
                state.env_start[restart] = state.env_state[restart]
                state.env_steps[restart] = 0
                state.env_return[restart] = 0.0
                state.env_episode[restart] = ids
                state.started += len(restart)
            if len(state.curve_episode) > 64:
                _compact(state)
    _compact(state)
    if progress is not None:
        progress(state)
    return state


CURVE_POINTS = 200_000
"""The learning curve keeps at most about this many episodes (every k-th by episode id)."""


def curve_stride(config: QConfig) -> int:
    """k: the learning curve records the episodes whose id is a multiple of k."""
    return max(1, config.episodes // CURVE_POINTS)


def _compact(state: TrainState) -> None:
    if len(state.curve_episode) > 1:
        state.curve_episode = [np.concatenate(state.curve_episode)]
        state.curve_return = [np.concatenate(state.curve_return)]
        state.curve_done = [np.concatenate(state.curve_done)]
        state.curve_start = [np.concatenate(state.curve_start)]


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """(S,) greedy action of each state (lowest index among ties)."""
    return np.argmax(q, axis=1)


def rollout(mdp: CellMDP, policy: np.ndarray, starts: np.ndarray, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Run a deterministic policy from many start states at once.

    Returns (total duration [s] in time mode or return in paper mode, finished) per start.
    """
    s = np.asarray(starts, dtype=np.int64).copy()
    total = np.zeros(len(s))
    measure = mdp.duration if mdp.mode == "time" else mdp.reward
    live = ~mdp.terminal[s]
    for _ in range(max_steps):
        if not live.any():
            break
        idx = np.flatnonzero(live)
        a = policy[s[idx]]
        total[idx] += measure[s[idx], a]
        s[idx] = mdp.next_state[s[idx], a]
        live[idx] = ~mdp.terminal[s[idx]]
    return total, mdp.terminal[s]


def config_json(config: QConfig) -> str:
    """The config as canonical JSON."""
    return json.dumps(asdict(config), sort_keys=True)


def train(
    mdp: CellMDP,
    config: QConfig,
    state: TrainState | None = None,
    progress: Progress | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    checkpoint: Callable[[TrainState], None] | None = None,
) -> TrainState:
    """Train to ``config.episodes``, from ``state`` when resuming.

    ``checkpoint`` is called at clean boundaries every ``config.checkpoint_every`` seconds and
    when ``should_stop`` becomes true (then :class:`Stop` is raised after the checkpoint).
    """
    state = state or TrainState.fresh(mdp, config)
    last = [time.monotonic(), 0.0]  # when the last checkpoint ended, how long it took

    def stop_now() -> bool:
        if should_stop():
            if checkpoint is not None:
                checkpoint(state)
            return True
        # At most every checkpoint_every seconds, and never more than a tenth of the time.
        wait = max(config.checkpoint_every, 10 * last[1])
        if checkpoint is not None and time.monotonic() - last[0] >= wait:
            t0 = time.monotonic()
            checkpoint(state)
            last[:] = [time.monotonic(), time.monotonic() - t0]
        return False

    runner = run_reference if config.envs == 1 else run_batched
    try:
        return runner(mdp, config, state, progress, stop_now)
    except StopRequested as stop:
        stop.state = state
        raise
