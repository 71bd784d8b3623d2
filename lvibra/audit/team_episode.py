"""One seeded episode with people on a cell of several arms, run and audited (the several-arm
form of :mod:`lvibra.audit.episode`).

Episode ``e`` is fixed by its number alone, as on one arm: its start table is drawn by
``numpy.random.default_rng(1000 + e)``, its people are seeded by ``e``; odd episodes run
under dynamic authority (every control agent plays greedy, or a policy file), even ones
under fixed authority (each arm VIBRA's order). Each arm is audited like a one-arm episode
(d against S_p in task motion at every 1 ms sample, nobody touched, its limits by finite
differences, its stops within T_s); no two arms may ever touch (their capsules' distance
at every sample where they could, :func:`lvibra.audit.arms.least_arm_distance`); every piece is
accounted for.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from lvibra.audit.arms import least_arm_distance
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
    """Run episode ``episode`` on ``scene`` (:class:`lvibra.sim.team_scene.TeamScene`);
    ``policy``: the dynamic episodes' chooser (None: greedy)."""
    from lvibra.learning.solvers.team_plan import fixed, greedy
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
    """Run episode ``episode`` of a cell of several arms (or take its ``result``) and audit it."""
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
    between = least_arm_distance(scene, [p.q for p in paths], scene.scenes[0].tick_k)
    if between <= 0.0:
        found.append(f"two arms touched ({between:.4f} m)")
    return EpisodeAudit(
        episode, str(start), str(episode_authority(episode)), bool(result.done), result.reason,
        float(result.total_s), int(result.preemptions), sum(len(p.t) for p in paths), measured, checked,
        float(margin), float(distance), tuple(found), between,
    )
