"""The collision agent's sensing: the FCL distance between the robot's links and the person in
the cell, and the protective separation distance S_p of the arm as it moves (ISO/TS 15066).

At a control tick the agent must stop the arm when the distance is within reach of S_p before
the next tick:

    d - (v_h + v_r_max) * tick <= max(S_p now, S_p at the next tick)

where v_r_max bounds the speed of the robot's points over the tick, so the separation stays
above S_p at every instant between ticks, not only at the ticks. S_p's stopping distance S_s
is the path of the stop the arm would make there (:meth:`Piece.stop`), measured along the
robot's surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lvibra.collision.ssm import protective_separation_distance
from lvibra.collision.surface import surface_path_length, surface_speed
from lvibra.sim.arm import Arm, Piece
from lvibra.sim.clock import Clock
from lvibra.sim.people import People
from lvibra.sim.scene import Scene
from lvibra.society.collision import Proximity

SLACK = 0.002
"""Added to the collision agent's look-ahead [m]: the chord of a point's path between two
ticks is shorter than its arc by far less than this."""
STOP_SAMPLES = 3
"""Configurations along a brake whose chords measure S_s (the stops are short and nearly
straight: the chords fall short of the arcs by far less than SLACK)."""
SPEED_MARGIN = 1.1
"""Bound on how much faster a robot point can move inside a tick than at either end of it."""


@dataclass(frozen=True)
class Separation:
    """What the collision agent measured while the arm moved near a person."""

    margin: float = math.inf
    """Smallest d - S_p over control ticks with the arm in task motion [m]."""
    distance: float | None = None
    """d at that tick [m]."""
    protective: float | None = None
    """S_p at that tick [m]."""
    braking: float = math.inf
    """Smallest d over ticks with the arm braking [m]."""


@dataclass(frozen=True)
class _Look:
    """S_p [m] and the fastest robot point [m/s] at one time step of a piece."""

    protective: float
    speed: float


class Monitor:
    """Measures, at a control tick, how close the person in the cell is to the arm and how much
    separation the arm needs; keeps the closest approaches (:class:`Separation`)."""

    def __init__(self, scene: Scene, arm: Arm, people: People, clock: Clock) -> None:
        self.scene = scene
        self.arm = arm
        self.people = people
        self.clock = clock
        self.separation = Separation()
        self._piece: Piece | None = None
        self._looks: dict[int, _Look] = {}

    def measure(self) -> Proximity | None:
        """The collision agent's sensor at the current tick: d, S_p and the look-ahead
        threshold of the arm in its current piece; None with nobody in the cell."""
        body = self.people.body(self.clock.k)
        if body is None:
            return None
        arm = self.arm
        piece, t = arm.piece, arm.t
        assert piece is not None, "the arm senses only while it executes a piece"
        d = self.scene.world.distance_to_group(arm.q, body)
        moving = piece.segment is not None and 0.0 < t < piece.segment.duration
        now = self._look(piece, t)
        tick = self.clock.tick_s
        # S_p and the robot speed over the coming tick: a dwell stays as it is; a segment (also
        # one about to start from rest) is looked up where it will be at the next tick.
        after = now if piece.segment is None else self._look(piece, min(t + tick, piece.segment.duration))
        reach = (self.scene.spec.safety.human_speed + SPEED_MARGIN * max(now.speed, after.speed)) * tick + SLACK
        if moving and d - now.protective < self.separation.margin:
            self.separation = replace(self.separation, margin=d - now.protective, distance=d,
                                      protective=now.protective)
        return Proximity(d, now.protective, max(now.protective, after.protective) + reach, moving)

    def record_braking(self, piece: Piece, t: float) -> None:
        """A tick while the arm brakes in ``piece`` at its local time ``t`` [s]: keep the
        smallest distance to the person, if one is in the cell."""
        body = self.people.body(self.clock.k)
        if body is not None:
            d = self.scene.world.distance_to_group(piece.state(t)[0], body)
            self.separation = replace(self.separation, braking=min(self.separation.braking, d))

    def _look(self, piece: Piece, t: float) -> _Look:
        """S_p and speed of ``piece`` at local time ``t`` [s], computed once per time step (the
        look-ahead of one tick is the value of the next)."""
        if piece is not self._piece:
            self._piece, self._looks = piece, {}
        k = round(t / self.clock.period)
        if k not in self._looks:
            self._looks[k] = self._look_at(piece, t)
        return self._looks[k]

    def _look_at(self, piece: Piece, t: float) -> _Look:
        safety, world = self.scene.spec.safety, self.scene.world
        stop = piece.stop(t, self.clock.period)
        if stop is None or piece.segment is None:
            return _Look(protective_separation_distance(safety, 0.0, 0.0), 0.0)
        q, qd, _ = piece.state(t)
        v_r = surface_speed(world, q, qd)
        s_now = piece.segment.path_state(t)[0]
        s_end = stop.path_state(stop.duration)[0]
        q0, d = piece.line()
        stopping = surface_path_length(world, [q0 + s * d for s in np.linspace(s_now, s_end, STOP_SAMPLES)])
        # T_s is the cell file's stopping time, or this stop's own when it takes longer.
        t_s = max(safety.stopping_time, stop.duration)
        return _Look(protective_separation_distance(safety, v_r, stopping, t_s), v_r)
