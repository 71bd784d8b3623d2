"""The independent safety audit of simulated episodes: separation against S_p at every 1 ms
sample, contact, limits by finite differences (what the suite and ``lvibra audit`` check)."""

from lvibra.audit.episode import (
    EpisodeAudit,
    audit_episode,
    episode_table,
    replay_command,
    run_episode,
)
from lvibra.audit.limits import finite_difference_violations, limit_violations
from lvibra.audit.separation import audit

__all__ = [
    "EpisodeAudit",
    "audit",
    "audit_episode",
    "episode_table",
    "finite_difference_violations",
    "limit_violations",
    "replay_command",
    "run_episode",
]
