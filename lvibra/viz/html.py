"""The browser replay: a :class:`~lvibra.viz.replay.Replay` recorded into one HTML file.

Drawn with viser (through Pinocchio's ``ViserVisualizer`` for the robots' visual meshes): the
scene is recorded frame by frame on a local viser server and written as viser's standalone
page, its client and the recording in one file that plays offline. The page has viser's
play/pause button, time slider and speed; the labels beside the table show the task time and
what every agent does.

Chosen over meshcat by measurement (README, "Browser replay"): for the same 40 s Panda scene at
30 frames/s, viser's page was 5.3 MB and the same bytes on every run; meshcat's static page was
16.7 MB and changed from run to run (random object ids).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from lvibra.cell.fixtures import Box, bin_box, part_boxes, table_box
from lvibra.cell.table import Content
from lvibra.errors import LvibraError
from lvibra.io import atomic_write_text
from lvibra.kinematics.robot import Robot
from lvibra.viz.replay import Replay, sample_at

FPS = 30
"""Frames recorded per second of task time."""
# The colours of the env's top view (lvibra.envs.top_view): a piece green, trash brown, the
# bins blue. No fixture is grey: the arms' meshes are (white, grey and black), so a test can
# tell them apart; the people are skin-coloured.
PIECE_RGB = (40, 160, 70)
TRASH_RGB = (120, 85, 50)
TABLE_RGB = (190, 170, 130)
GRID_RGB = (120, 90, 50)
BIN_RGB = (60, 100, 200)
HUMAN_RGB = (230, 150, 110)
TRASH_SCALE = (0.7, 0.7, 0.5)
"""A trash item's box relative to a part's box (x, y, z)."""


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """viser talks on stdout (its banner, "Server stopped"); lvibra's stdout holds results only."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    return pin.Quaternion(rotation).coeffs()[[3, 0, 1, 2]]


def _add_box(scene: Any, name: str, box: Box, rgb: tuple[int, int, int], scale: tuple[float, ...] = (1, 1, 1),
             lift: float = 0.0) -> Any:
    size = tuple(s * k for s, k in zip(box.size, scale))
    center = (box.center[0], box.center[1], box.center[2] - box.size[2] / 2 + size[2] / 2 + lift)
    return scene.add_box(name, color=rgb, dimensions=size, position=center)


class _Recorder:
    """The scene's nodes and how they change, on a viser server that records what it sends."""

    def __init__(self, server: Any, replay: Replay, captions: bool) -> None:
        from pinocchio.visualize import ViserVisualizer

        self.server, self.replay = server, replay
        scene = server.scene
        spec = replay.cells[0]
        scene.set_up_direction("+z")
        # Image-based lighting and shadows cost a software renderer (a headless browser, a
        # laptop without a GPU) most of its frame time; plain lights show the cell as well.
        scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient("/lights/ambient", intensity=1.2)
        scene.add_light_hemisphere("/lights/sky", intensity=0.8)
        _add_box(scene, "/fixtures/table", table_box(spec), TABLE_RGB)
        for k, cell in enumerate(replay.cells):
            _add_box(scene, f"/fixtures/pack_bin_{k}", bin_box(cell, cell.pack), BIN_RGB)
        g = spec.grid
        top = spec.table.height + 5e-4
        scene.add_grid("/fixtures/grid", width=g.cols * g.pitch, height=g.rows * g.pitch, cell_size=g.pitch,
                       plane="xy", position=(g.center[0], g.center[1], top), section_size=g.pitch,
                       cell_color=GRID_RGB, section_color=GRID_RGB, infinite_grid=False, fade_distance=100.0)
        self.pieces, self.trash_on_table, self.trash_on_piece = [], [], []
        for i, box in enumerate(part_boxes(spec)):
            self.pieces.append(_add_box(scene, f"/parts/c{i}/piece", box, PIECE_RGB))
            self.trash_on_table.append(_add_box(scene, f"/parts/c{i}/trash", box, TRASH_RGB, TRASH_SCALE))
            self.trash_on_piece.append(_add_box(scene, f"/parts/c{i}/trash_on_piece", box, TRASH_RGB, TRASH_SCALE,
                                                lift=box.size[2]))
        self.visualizers = []
        for cell, arm in zip(replay.cells, replay.arms):
            robot = Robot(cell)
            vis = ViserVisualizer(robot.model, robot.collision_model, robot.visual_model())
            vis.initViewer(viewer=server, open=False)
            vis.loadViewerModel(rootNodeName=f"/robots/{arm.name or 'arm'}", collision_color=None)
            vis.displayCollisions(False)
            self.visualizers.append(vis)
        self.humans = [self._add_human(h.id, h.capsules) for h in replay.humans]
        # The captions stand in a column over the far table edge, the camera looks from the
        # table's -y side, so the arm, the grid and the people walking in from +x stay clear.
        (cx, cy), (sx, sy), z0 = spec.table.center, spec.table.size, spec.table.height
        rows = ("title", "time", *replay.rows) if captions else ()
        self.labels = {row: scene.add_label(f"/captions/{i:02d}", row, anchor="center-left",
                                            position=(cx - sx / 2, cy + sy / 2 + 0.1, z0 + 1.0 - 0.09 * i))
                       for i, row in enumerate(rows)}
        self.shown: dict[str, Any] = {}
        server.initial_camera.position = (cx + 0.1, cy - 1.6, z0 + 0.9)
        server.initial_camera.look_at = (cx + 0.05, cy, z0 + 0.3)

    def _add_human(self, hid: int, capsules: dict[str, tuple[float, list[list[float]], list[list[float]]]]) -> list[Any]:
        import trimesh

        out = []
        for name, (radius, a, b) in capsules.items():
            length = float(np.linalg.norm(np.subtract(b[0], a[0]))) if a else 0.0
            mesh = trimesh.creation.capsule(height=length, radius=radius, count=[12, 12])
            out.append(self.server.scene.add_mesh_simple(
                f"/people/{hid}/{name}", vertices=np.asarray(mesh.vertices, dtype=np.float32),
                faces=np.asarray(mesh.faces, dtype=np.uint32), color=HUMAN_RGB, visible=False))
        return out

    def frame(self, t: float) -> None:
        """Put everything where it is at time ``t`` [s]."""
        replay = self.replay
        for vis, arm in zip(self.visualizers, replay.arms):
            vis.display(arm.q[sample_at(arm.t, t)])
        table = replay.table_at(t)
        for i, content in enumerate(table.cells):
            self._show(self.pieces[i], content in (Content.PIECE, Content.PIECE_TRASH))
            self._show(self.trash_on_table[i], content is Content.TRASH)
            self._show(self.trash_on_piece[i], content is Content.PIECE_TRASH)
        for track, handles in zip(replay.humans, self.humans):
            inside = bool(track.t) and track.t[0] <= t <= track.t[-1]
            for handle, (_, a, b) in zip(handles, track.capsules.values()):
                self._show(handle, inside)
                if inside:
                    k = sample_at(track.t, t)
                    self._place_capsule(handle, np.asarray(a[k]), np.asarray(b[k]))
        captions = replay.captions_at(t)
        self._say("title", replay.title)
        self._say("time", f"t = {t + replay.offset:6.2f} s   table {table}")
        for row, text in captions.items():
            self._say(row, f"{row}: {text}" if text else f"{row}: -")

    def _show(self, handle: Any, visible: bool) -> None:
        if handle.visible != visible:
            handle.visible = visible

    def _say(self, row: str, text: str) -> None:
        if row in self.labels and self.shown.get(row) != text:
            self.labels[row].text = text
            self.shown[row] = text

    @staticmethod
    def _place_capsule(handle: Any, a: np.ndarray, b: np.ndarray) -> None:
        axis = b - a
        length = float(np.linalg.norm(axis))
        z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
        handle.position = tuple((a + b) / 2)
        handle.wxyz = tuple(_wxyz(rotation))


MAX_FRAMES = 200_000
"""Frames a page may hold (about 1.9 h of task time at 30 frames/s). Measured: a Panda page
is 4.9 MB for a 13 s run with people and 5.1 MB for a 37 s one (about 0.01 MB per second
beyond the meshes and viser's client)."""


def frame_times(duration: float, fps: int = FPS) -> list[float]:
    """The times [s] a page draws: every 1/fps from 0, and the end (the run's last state)."""
    frames = int(np.floor(duration * fps + 1e-9)) + 1
    if frames > MAX_FRAMES:
        raise LvibraError(f"a replay of {duration:g} s at {fps} frames/s is {frames} frames, over {MAX_FRAMES}; "
                          "replay a stretch of it (--start, --end)")
    times = [k / fps for k in range(frames)]
    return times + [duration] if duration - times[-1] > 1e-9 else times


def replay_html(replay: Replay, fps: int = FPS, captions: bool = True) -> str:
    """The replay as one self-contained HTML page (the same page for the same replay);
    ``captions``: the task time and every agent's doing beside the table."""
    try:
        import viser
    except ImportError:  # pragma: no cover - viser is a dependency
        raise LvibraError("the browser replay needs viser: pip install viser") from None
    if not 1 <= fps <= 120:
        raise LvibraError(f"fps = {fps} must be in [1, 120] frames per second")
    times = frame_times(replay.duration, fps)
    with _quiet():
        server = viser.ViserServer(host="127.0.0.1", port=8765, verbose=False)
        try:
            recorder = _Recorder(server, replay, captions)
            serializer = server.get_scene_serializer()
            for t, later in zip(times, [*times[1:], times[-1] + 1.0 / fps]):
                recorder.frame(t)
                serializer.insert_sleep(later - t)
            html = serializer.as_html()
        finally:
            server.stop()
    return html


def write_replay_html(path: Path | str, replay: Replay, fps: int = FPS, captions: bool = True) -> None:
    """Write :func:`replay_html` to ``path`` atomically."""
    atomic_write_text(path, replay_html(replay, fps, captions))


__all__ = ["FPS", "MAX_FRAMES", "frame_times", "replay_html", "write_replay_html"]
