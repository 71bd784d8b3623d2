"""The distance between two arms of a shared cell at every sample, audited independently:
segment-to-segment distances of the arms' capsules and spheres (Pinocchio's geometry
placements, :func:`lvibra.audit.separation.robot_capsules`), nothing of python-fcl."""

from __future__ import annotations

import itertools

import numpy as np

from lvibra.audit.separation import MAX_SPEED, robot_capsules, segment_distances


def arm_distances(scene, q0: np.ndarray, q1: np.ndarray, stride: int, pair: tuple[int, int] = (0, 1)) -> np.ndarray:
    """A lower bound of the distance between the capsules of arms ``pair`` (at ``q0`` and
    ``q1``) at every sample, (K,) [m]:
    the distance itself at every ``stride``-th sample (a control tick), and at every sample
    between two where the arms might close in to touching (no point of either arm moves faster
    than MAX_SPEED); elsewhere the farther neighbour's distance less that closing. ``scene``:
    the scene of the arms (:class:`lvibra.sim.cell_scene.CellScene`)."""
    n = len(q0)
    closing = 2 * MAX_SPEED * stride * scene.period
    coarse = np.arange(0, n, stride)
    worlds = (scene.scenes[pair[0]].world, scene.scenes[pair[1]].world)
    at = _distances(worlds, q0[coarse], q1[coarse])
    after = np.append(at[1:], at[-1])
    bound = np.repeat(np.maximum(at, after), stride)[:n] - closing
    bound[coarse] = at
    fine = np.flatnonzero(bound <= 0.0)
    for chunk in np.array_split(fine, max(1, -(-len(fine) // 500))):
        if len(chunk):
            bound[chunk] = _distances(worlds, q0[chunk], q1[chunk])
    return bound


def _capsules(world, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, radius) of every moving shape at each configuration, (K, M, 3) and (M,)."""
    caps = [robot_capsules(world, q) for q in qs]
    return np.array([c[0] for c in caps]), np.array([c[1] for c in caps]), caps[0][2]


def least_arm_distance(scene, qs: list[np.ndarray], stride: int) -> float:
    """The least of :func:`arm_distances` over every pair of arms, each arm's samples ``qs[k]`` [m]."""
    return min(float(arm_distances(scene, qs[i], qs[j], stride, (i, j)).min())
               for i, j in itertools.combinations(range(len(qs)), 2))


def _distances(worlds, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    (a0, b0, r0), (a1, b1, r1) = (_capsules(w, q) for w, q in zip(worlds, (q0, q1), strict=True))
    d = segment_distances(a0[:, :, None], b0[:, :, None], a1[:, None], b1[:, None]) - r0[:, None] - r1[None]
    return d.min(axis=(1, 2))
