"""Clock: simulation time in whole motion periods, control ticks on a global grid."""

from __future__ import annotations

import sys
from collections.abc import Callable

from lvibra.society.messages import Postbox


class TimeLimitReached(Exception):
    """Internal: the episode's time limit came in the middle of an action; the episode ends
    there, whatever the arm or the people were doing."""


NO_LIMIT = sys.maxsize
"""The time limit of a clock that has none [time steps]."""


class Clock:
    """The time of one episode. Setting it sets the society's time too, so messages carry it."""

    def __init__(self, period: float, tick_k: int, society: Postbox, limit_k: int = NO_LIMIT) -> None:
        self.period = period
        """One time step [s]."""
        self.tick_k = tick_k
        """The control tick, in time steps."""
        self.k = 0
        """Now, in time steps."""
        self.limit_k = limit_k
        """The time limit, in time steps."""
        self._society = society

    @property
    def tick_s(self) -> float:
        """The control tick [s]."""
        return self.tick_k * self.period

    def now(self, k: int | None = None) -> float:
        """Time step ``k`` (default: now) in seconds, rounded to 1 ns against summation noise."""
        return round((self.k if k is None else k) * self.period, 9)

    def set(self, k: int) -> None:
        """Move to time step ``k``."""
        self.k = k
        self._society.now = self.now(k)

    def reached(self, k: int) -> bool:
        """True when time step ``k`` is at or past the time limit."""
        return k >= self.limit_k

    def ticks(self, k0: int, k1: int) -> list[int]:
        """The control ticks in (k0, k1), and the time limit where it falls in there too."""
        ticks = list(range(self.next_tick(k0), k1, self.tick_k))
        if k0 < self.limit_k < k1 and self.limit_k % self.tick_k:
            ticks = sorted([*ticks, self.limit_k])
        return ticks

    def next_tick(self, k: int) -> int:
        """The first control tick after time step ``k``."""
        return (k // self.tick_k + 1) * self.tick_k


def leading(quiet: Callable[[int], bool], estimate: float) -> int:
    """How many of i = 0, 1, 2, ... ``quiet(i)`` holds for before it first fails (it holds for
    a run of them, then never again), found from ``estimate`` (a rough count, any float) with
    the test itself deciding at the boundary."""
    n = max(int(estimate), 0)
    while n > 0 and not quiet(n - 1):
        n -= 1
    while quiet(n):
        n += 1
    return n
