"""``lvibra replay`` and ``--html`` on ``plan`` and ``simulate``: a run's page and the replay of
its timeline are the same bytes; a plan's trajectory file replays; two arms are both drawn;
bad input exits 2 with one line and writes nothing."""

from __future__ import annotations

import pytest

from tests.cli import lvibra as run
from tests.test_cli_simulate import ARGS as SIMULATE
from tests.test_cli_team import CELL as TWO_ARMS
from tests.viz.recording import recording

pytestmark = pytest.mark.slow  # replay pages with the robots' meshes

PLAN = ("plan", "--table", "PT,T;P,*")


def robots(html: str) -> set[str]:
    return {m["name"].split("/")[2] for _, m in recording(html)["messages"]
            if m.get("name", "").startswith("/robots/") and m["type"] == "GlbMessage"}


def test_a_runs_page_is_the_replay_of_its_timeline(tmp_path):
    timeline, live, again = tmp_path / "run.json", tmp_path / "live.html", tmp_path / "again.html"
    result = run(*SIMULATE, "--timeline", str(timeline), "--html", str(live))
    assert result.returncode == 0, result.stderr
    # Results only on stdout: viser's banner and "Server stopped" do not reach it.
    assert result.stdout.startswith("simulated [") and "viser" not in result.stdout.lower()
    assert f"wrote {live}" in result.stderr
    replayed = run("replay", str(timeline), "-o", str(again), "--start", "0")
    assert replayed.returncode == 0, replayed.stderr
    assert again.read_bytes() == live.read_bytes()


def test_a_plan_replays_from_html_and_from_its_trajectory_file(tmp_path):
    page, export, replayed = tmp_path / "plan.html", tmp_path / "plan.csv", tmp_path / "replayed.html"
    result = run(*PLAN, "--html", str(page), "--export", str(export))
    assert result.returncode == 0, result.stderr
    assert robots(page.read_text()) == {"arm"}
    result = run("replay", str(export), "--table", "PT,T;P,*", "-o", str(replayed))
    assert result.returncode == 0, result.stderr
    duration = recording(page.read_text())["durationSeconds"]
    assert recording(replayed.read_text())["durationSeconds"] == duration


def test_two_arms_are_both_drawn(tmp_path):
    page, export, replayed = tmp_path / "two.html", tmp_path / "two.mcap", tmp_path / "replayed.html"
    result = run("plan", *TWO_ARMS, "--table", "P,T;PT,P", "--html", str(page), "--export", str(export))
    assert result.returncode == 0, result.stderr
    assert robots(page.read_text()) == {"west", "east"}
    result = run("replay", str(export), *TWO_ARMS, "--table", "P,T;PT,P", "-o", str(replayed))
    assert result.returncode == 0, result.stderr
    assert robots(replayed.read_text()) == {"west", "east"}


def test_bad_replay_input_exits_2_with_one_line(tmp_path):
    export = tmp_path / "plan.json"
    assert run(*PLAN, "--export", str(export)).returncode == 0
    out = tmp_path / "out.html"
    cases = [
        (("replay", str(tmp_path / "none.json"), "-o", str(out)), "does not exist"),
        (("replay", str(export), "-o", str(tmp_path / "out.png")), "--output"),
        (("replay", str(export), "-o", str(out)), "give its start table with --table"),
        (("replay", str(export), "--table", "PT,T;P,*", "--start", "5", "--end", "3", "-o", str(out)),
         "give 0 <= start < end"),
        ((*PLAN, "--html", str(tmp_path / "page.txt")), "--html"),
    ]
    for args, says in cases:
        result = run(*args)
        assert result.returncode == 2, (args, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and says in lines[0], (args, result.stderr)
        assert "Traceback" not in result.stderr
    assert not out.exists()
