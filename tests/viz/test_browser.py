"""The replay page in a real browser: headless Chromium (Debian's ``chromium``) draws the robot,
the robot moves between two moments, and the person of the run is drawn.

The page's fixtures are never grey and the arm's meshes are (Panda: white, grey, black), so the
arm's pixels are the grey ones outside the page's chrome (the playback bar and, in a software
renderer, viser's notice); the people are skin-coloured. Skipped, saying why, where no Chromium
is on PATH outside CI; in CI (``CI`` set) it must run.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest
from matplotlib import image

from lvibra.cell.spec import load_cell
from lvibra.cell.table import TableState
from lvibra.sim.simulator import CellSimulator
from lvibra.society.authority import Authority
from lvibra.viz.html import write_replay_html
from lvibra.viz.replay import replay_of_sim
from tests.conftest import model_for

pytestmark = pytest.mark.slow  # two screenshots of Chromium rendering WebGL in software

WIDTH, HEIGHT = 640, 400
CHROME = {"bar": 45, "notice": (290, 140)}
"""Page chrome to leave out [px]: the playback bar's height, the notice's width and height."""
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("CI must run the browser test: .ci/run installs Debian's chromium when it is missing")
        pytest.skip("no chromium on PATH (apt-get install chromium); CI installs it and runs this test")
    return CHROMIUM


QUIET = ("--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-default-apps", "--disable-extensions")
"""No connections of Chromium's own (updates, sync, first-run pages): on a machine without the
internet each is refused or times out, and they doubled a screenshot's time (14 s against 7)."""


def screenshot(chromium: str, page, at_ms: int, out) -> np.ndarray:
    """The page after ``at_ms`` of (virtual) time, as (H, W, 3) floats in [0, 1]."""
    subprocess.run(
        [chromium, "--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", *QUIET,
         f"--user-data-dir={out.parent / (out.stem + '-profile')}",
         f"--window-size={WIDTH},{HEIGHT}", f"--screenshot={out}", f"--virtual-time-budget={at_ms}",
         page.as_uri()],
        capture_output=True, timeout=400, check=True)
    return image.imread(out)[..., :3]


def content(shot: np.ndarray) -> np.ndarray:
    """A mask of the scene's own pixels: everything but the page chrome."""
    mask = np.ones(shot.shape[:2], dtype=bool)
    mask[-CHROME["bar"]:, :] = False
    mask[: CHROME["notice"][1], : CHROME["notice"][0]] = False
    return mask


def arm_pixels(shot: np.ndarray) -> np.ndarray:
    spread = shot.max(axis=2) - shot.min(axis=2)
    return content(shot) & (spread < 0.06) & (shot.max(axis=2) < 0.93)


def person_pixels(shot: np.ndarray) -> np.ndarray:
    r, g, b = shot[..., 0], shot[..., 1], shot[..., 2]
    return content(shot) & (r - g > 0.2) & (g - b > 0.08)


def test_chromium_draws_the_robot_moving_and_the_person(browser, tmp_path):
    spec = load_cell("panda")
    start = TableState.parse("PT,T;P,*")
    result = CellSimulator(spec, model_for("panda", 2, 2)).run(start, Authority.FIXED, None, 12.0, 2, 60.0)
    # From 7.9 s: the arm, restarted, moves at speed while the person who stopped it still
    # stands at the table (leaving at 8.47 s).
    replay = replay_of_sim(result, start).clip(7.9, 9.0)
    person = replay.humans[0]
    assert person.t[0] == 0 and person.t[-1] > 0.4
    page = tmp_path / "replay.html"
    write_replay_html(page, replay, captions=False)
    # Early moments: every frame to a moment is drawn in software (about 30 ms of wall time
    # a millisecond of page time), and by 150 ms the meshes are in. The second shot 300 ms
    # later: at 150 ms apart, one CI run on a loaded machine saw the arm move by 123 pixels
    # only (the meshes came in late there), under the 10 % asked.
    first = screenshot(browser, page, 150, tmp_path / "first.png")
    second = screenshot(browser, page, 450, tmp_path / "second.png")
    arm_a, arm_b = arm_pixels(first), arm_pixels(second)
    assert arm_a.sum() > 800 and arm_b.sum() > 800, "the arm is not drawn"
    moved = (arm_a ^ arm_b).sum()
    assert moved > 0.1 * min(arm_a.sum(), arm_b.sum()), f"the arm has not moved: {moved} pixels differ"
    assert person_pixels(first).sum() > 100, "the person in the cell is not drawn"
