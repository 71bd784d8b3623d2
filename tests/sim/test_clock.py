"""The clock counts whole motion periods and stamps the society's messages."""

from __future__ import annotations

from lvibra.sim.clock import Clock


class Box:
    now = 0.0


def test_time_steps_ticks_and_the_society_time():
    box = Box()
    clock = Clock(0.001, 10, box)
    clock.set(1234)
    assert clock.now() == 1.234 and box.now == 1.234 and clock.now(7) == 0.007
    assert clock.tick_s == 0.01
    assert clock.next_tick(1234) == 1240 and clock.next_tick(1240) == 1250 and clock.next_tick(0) == 10
