"""The learning curve of a run: every k-th finished episode's return, finish and start state."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from lvibra.learning.tabular.config import QConfig

CURVE_POINTS = 200_000
"""The learning curve keeps at most about this many episodes (every k-th by episode id)."""


def curve_stride(config: QConfig) -> int:
    """k: the learning curve records the episodes whose id is a multiple of k."""
    return max(1, config.episodes // CURVE_POINTS)


class CurvePoints(NamedTuple):
    """The recorded episodes, ordered by episode id."""

    episode: np.ndarray
    """(E,) episode ids."""
    ret: np.ndarray
    """(E,) return of each episode (minus its task time [s] with the time reward)."""
    done: np.ndarray
    """(E,) True where the episode finished the task."""
    start: np.ndarray
    """(E,) start state of each episode."""


@dataclass
class LearningCurve:
    """Finished episodes as they come (appended in batches, compacted now and then)."""

    episode: list[np.ndarray] = field(default_factory=list)
    ret: list[np.ndarray] = field(default_factory=list)
    done: list[np.ndarray] = field(default_factory=list)
    start: list[np.ndarray] = field(default_factory=list)
    _pending: list[tuple[int, float, bool, int]] = field(default_factory=list, repr=False)
    """Single episodes not yet joined into a batch (see :meth:`add_one`)."""

    def add(self, episode: np.ndarray, ret: np.ndarray, done: np.ndarray, start: np.ndarray) -> None:
        """Record a batch of finished episodes."""
        self.episode.append(episode)
        self.ret.append(ret)
        self.done.append(done)
        self.start.append(start)
        if len(self.episode) > 64:
            self.compact()

    def add_one(self, episode: int, ret: float, done: bool, start: int) -> None:
        """Record one finished episode (kept aside and added as a batch of 1024)."""
        self._pending.append((episode, ret, done, start))
        if len(self._pending) >= 1024:
            self._flush()

    def _flush(self) -> None:
        if self._pending:
            e, r, d, s = zip(*self._pending, strict=True)
            self._pending = []
            self.add(np.array(e, dtype=np.int64), np.array(r, dtype=float), np.array(d, dtype=bool),
                     np.array(s, dtype=np.int64))

    def compact(self) -> None:
        """Join the recorded batches into one."""
        self._flush()
        if len(self.episode) > 1:
            self.episode, self.ret, self.done, self.start = (
                [np.concatenate(part)] for part in (self.episode, self.ret, self.done, self.start))

    def points(self) -> CurvePoints:
        """Every recorded episode, ordered by episode id."""
        self._flush()
        if not self.episode:
            z = np.zeros(0, dtype=np.int64)
            return CurvePoints(z, np.zeros(0), np.zeros(0, dtype=bool), z)
        e = np.concatenate(self.episode)
        order = np.argsort(e, kind="stable")
        return CurvePoints(e[order], np.concatenate(self.ret)[order], np.concatenate(self.done)[order],
                           np.concatenate(self.start)[order])

    def arrays(self) -> dict[str, np.ndarray]:
        """The curve as named arrays (for a checkpoint file)."""
        p = self.points()
        return {"curve_episode": p.episode, "curve_return": p.ret, "curve_done": p.done, "curve_start": p.start}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> LearningCurve:
        """Inverse of :meth:`arrays`."""
        if not len(a["curve_episode"]):
            return cls()
        return cls(episode=[a["curve_episode"].copy()], ret=[a["curve_return"].copy()],
                   done=[a["curve_done"].copy()], start=[a["curve_start"].copy()])
