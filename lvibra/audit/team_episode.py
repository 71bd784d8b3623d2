"""One seeded episode with people on a two-arm cell, run and audited (the two-arm form of
:mod:`lvibra.audit.episode`).

Episode ``e`` is fixed by its number alone, as on one arm: its start table is drawn by
``numpy.random.default_rng(1000 + e)``, its people are seeded by ``e``; odd episodes run
under dynamic authority (both control agents play greedy, or a two-arm policy file), even ones
under fixed authority (each arm VIBRA's order). Each arm is audited like a one-arm episode
(d against S_p in task motion at every 1 ms sample, nobody touched, its limits by finite
differences, its stops within T_s); the two arms must never touch (their capsules' distance
at every sample where they could, :func:`lvibra.audit.arms.arm_distances`); every piece is
accounted for.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from lvibra.audit.arms import arm_distances
from lvibra.audit.episode import (
    TIME_LIMIT_S,
    EpisodeAudit,
    accounting,
    episode_authority,
    episode_table,
)
from lvibra.audit.limits import limit_violations
from lvibra.audit.separation import audit
from lvibra.society.authority import Authority


def run_team_episode(scene: Any, episode: int, humans_per_min: float, policy: Any = None) -> Any:
    """Run episode ``episode`` on two-arm ``scene`` (:class:`lvibra.sim.team_scene.TeamScene`);
    ``policy``: the dynamic episodes' chooser (None: greedy)."""
    from lvibra.learning.team_plan import fixed, greedy
    from lvibra.sim.team import simulate_team

    layout = scene.team.layout
    if episode_authority(episode) is Authority.FIXED:
        chooser = fixed
    else:
        chooser = policy if policy is not None else greedy
    table = episode_table(layout.rows, layout.cols, episode)
    return simulate_team(scene, table, chooser, humans_per_min, seed=episode, time_limit_s=TIME_LIMIT_S)


def audit_team_episode(scene: Any, episode: int, humans_per_min: float, policy: Any = None,
                       result: Any = None) -> EpisodeAudit:
    """Run two-arm episode ``episode`` (or take its ``result``) and audit it."""
    if result is None:
        result = run_team_episode(scene, episode, humans_per_min, policy)
    team = scene.team
    start = episode_table(team.layout.rows, team.layout.cols, episode)
    found = accounting(start, result, sum(result.packed))
    paths = result.trajectories()
    margin, distance = float("inf"), float("inf")
    measured, checked = 0, 0
    intrusions = SimpleNamespace(intrusions=result.intrusions, period=team.period)
    for k, (path, model) in enumerate(zip(paths, team.models, strict=True)):
        arm = team.names[k]
        sim = SimpleNamespace(scene=scene.scenes[k], spec=scene.scenes[k].spec, model=model)
        checks = audit(sim, intrusions, path)
        margin, distance = min(margin, checks["margin"]), min(distance, checks["distance"])
        measured, checked = measured + int(checks["measured"]), checked + int(checks["checked"])
        if checks["margin"] < 0.0:
            found.append(f"arm {arm} moved {-checks['margin']:.4f} m inside S_p")
        if checks["distance"] <= 0.0:
            found.append(f"arm {arm} touched a person")
        found += [f"arm {arm}: {v}" for v in limit_violations(path, model.limits, *model.position_limits)]
        brakes = [p.n * team.period for p in result.pieces[k] if p.action == "brake"]
        limit = scene.scenes[k].spec.safety.stopping_time
        if max(brakes, default=0.0) > limit:
            found.append(f"arm {arm}: a stop took {max(brakes):.3f} s, more than T_s = {limit} s")
    between = float(arm_distances(scene, paths[0].q, paths[1].q, scene.scenes[0].tick_k).min())
    if between <= 0.0:
        found.append(f"the arms touched ({between:.4f} m)")
    return EpisodeAudit(
        episode, str(start), str(episode_authority(episode)), bool(result.done), result.reason,
        float(result.total_s), int(result.preemptions), sum(len(p.t) for p in paths), measured, checked,
        float(margin), float(distance), tuple(found), between,
    )
