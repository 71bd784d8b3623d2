"""Clock: simulation time in whole motion periods, control ticks on a global grid."""

from __future__ import annotations

from lvibra.society.messages import Postbox


class Clock:
    """The time of one episode. Setting it sets the society's time too, so messages carry it."""

    def __init__(self, period: float, tick_k: int, society: Postbox) -> None:
        self.period = period
        """One time step [s]."""
        self.tick_k = tick_k
        """The control tick, in time steps."""
        self.k = 0
        """Now, in time steps."""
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

    def next_tick(self, k: int) -> int:
        """The first control tick after time step ``k``."""
        return (k // self.tick_k + 1) * self.tick_k
