"""The browser replay: what a run or a plan did, drawn in 3D in one offline HTML page."""

from lvibra.viz.html import FPS, replay_html, write_replay_html
from lvibra.viz.replay import (
    Caption,
    Replay,
    read_replay,
    replay_of_paths,
    replay_of_plan,
    replay_of_sim,
)

__all__ = [
    "FPS",
    "Caption",
    "Replay",
    "read_replay",
    "replay_html",
    "replay_of_paths",
    "replay_of_plan",
    "replay_of_sim",
    "write_replay_html",
]
