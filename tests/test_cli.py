"""The CLI: the documented commands work; bad input exits 2 with one line and no traceback."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvibra.io import JSON_DIGITS
from lvibra.motion.trajectory import read_trajectory
from tests.cli import launched
from tests.cli import lvibra as run
from tests.limits import assert_within_limits


def test_robots_lists_the_shipped_cells_from_any_folder(tmp_path):
    # From a folder outside the checkout, in a fresh interpreter: the installed package must
    # find its cell files.
    result = launched("robots", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[1].split()[:5] == ["panda", "1", "panda_description/urdf/panda_collision.urdf", "7", "2x2"]
    assert lines[2].split()[:5] == ["panda2", "2", "panda_description/urdf/panda_collision.urdf", "7", "3x3"]
    assert lines[3].split()[:5] == ["panda2_dense", "2", "panda_description/urdf/panda_collision.urdf", "7", "4x4"]
    assert lines[4].split()[:5] == ["panda3", "3", "panda_description/urdf/panda_collision.urdf", "7", "3x2"]
    assert lines[5].split()[:5] == ["panda_dense", "1", "panda_description/urdf/panda_collision.urdf", "7", "5x5"]
    assert lines[6].split()[:5] == ["ur5", "1", "ur_description/urdf/ur5_robot.urdf", "6", "2x2"]
    assert lines[7].split()[:5] == ["xarm7", "1", "xarm_description/urdf/xarm7.urdf", "7", "2x2"]


def test_cell_show_reports_locations_durations_and_q_table_size():
    result = run("cell", "show", "--rows", "3", "--cols", "3")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "grid 3x3" in out
    for name in ("home", "c0", "c8", "pack"):
        assert any(line.startswith(name + " ") for line in out.splitlines()), name
    assert out.count("solved:") == 10
    assert "Q-table (paper, N x C^N x Na): 9 x 4^9 x 11 = 25,952,256" in out
    assert "11 x 4^9 x 11 = 31,719,424" in out


@pytest.mark.slow
def test_export_model_json_and_trajectories(tmp_path):
    model_file = tmp_path / "model.json"
    traj_file = tmp_path / "traj.json"
    result = run("cell", "export-model", "--cell", "panda", "-o", str(model_file), "--trajectories", str(traj_file))
    assert result.returncode == 0, result.stderr
    data = json.loads(model_file.read_text())
    assert data["cell"] == "panda" and data["rows"] == 2 and data["cols"] == 2
    assert data["robot_urdf"] == "panda_description/urdf/panda_collision.urdf"
    assert data["tool_frame"] == "panda_hand_tcp" and len(data["base_pose"]) == 6
    assert data["locations"] == ["home", "c0", "c1", "c2", "c3", "pack"]
    assert np.array(data["location_xyz"]).shape == (6, 3)
    assert np.array(data["location_q"]).shape == (6, 7)
    assert np.array(data["move_s"]).shape == (6, 4)
    assert len(data["assemble_s"]) == len(data["assemble_fail_s"]) == len(data["clean_s"]) == 4
    assert set(data["limits"]) == {"velocity", "acceleration", "jerk"}
    trajectory = read_trajectory(traj_file)
    assert trajectory.dt == 0.001 and trajectory.joint_names == tuple(data["joint_names"])
    actions = {s.action for s in trajectory.segments}
    assert actions == {"move", "assemble", "assemble_fail", "clean", "connect"}
    # Each primitive's segment lasts exactly its exported duration.
    move = next(s for s in trajectory.segments if s.label == "move home->c2")
    assert move.t1 - move.t0 == pytest.approx(data["move_s"][0][2], abs=1e-9)
    from lvibra.motion.ruckig_adapter import RuckigLimits

    limits = RuckigLimits(*(np.array(data["limits"][k]) for k in ("velocity", "acceleration", "jerk")))
    assert_within_limits(trajectory, limits, -np.inf, np.inf, resolution=10.0**-JSON_DIGITS)


@pytest.mark.slow
def test_export_trajectories_as_csv(tmp_path):
    csv_file = tmp_path / "traj.csv"
    result = run("cell", "export-model", "-o", str(tmp_path / "m.json"), "--trajectories", str(csv_file))
    assert result.returncode == 0, result.stderr
    header = csv_file.read_text().splitlines()[0].split(",")
    assert header[0] == "t" and header[1] == "segment" and len(header) == 2 + 3 * 7


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("cell", "show", "--rows", "0"), r"--rows 0 is invalid: expected an integer in \[1, 8\]"),
        (("cell", "show", "--cols", "8"), r"the grid does not fit the table: grid\.cols = 8"),
        (("cell", "show", "--cell", "kuka"), r"unknown cell 'kuka'; shipped cells: panda, panda2, panda2_dense, panda3, panda_dense, ur5, xarm7"),
        (("cell", "export-model", "-o", "/nonexistent/dir/m.json"), r"cannot write /nonexistent/dir/m\.json: folder /nonexistent/dir does not exist"),
        (("cell", "export-model", "-o", "m.json", "--trajectories", "t.txt"), r"--trajectories t\.txt: use a \.json or \.csv or \.mcap name"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, args, message):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lvibra: error: ")
    import re

    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "m.json").exists()


def test_bad_cell_file_exits_2_naming_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    from lvibra.cell.spec import robots_dir

    bad.write_text((robots_dir() / "panda.toml").read_text().replace("pitch = 0.12", "pitch = -0.12"))
    result = run("cell", "show", "--cell", str(bad))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "grid.pitch = -0.12 is invalid: expected a number > 0 [m]" in result.stderr


def test_unknown_option_is_a_usage_error():
    result = run("cell", "show", "--bogus")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "No such option" in result.stderr


def test_existing_output_survives_a_failed_run(tmp_path):
    out = tmp_path / "m.json"
    out.write_text("precious")
    result = run("cell", "export-model", "--rows", "0", "-o", str(out))
    assert result.returncode == 2
    assert out.read_text() == "precious"


def test_version_and_short_help_on_every_command():
    from lvibra._version import __version__

    def in_process(*args: str) -> str:  # the launched command is run first; this is its app
        result = run(*args)
        assert result.returncode == 0, args
        return result.stdout

    assert launched("--version").stdout.strip() == f"lvibra {__version__}"
    assert in_process("-V").strip() == f"lvibra {__version__}"
    for command in (("robots",), ("cell", "show"), ("cell", "export-model"), ("train",), ("plan",), ("simulate",),
                    ("paper", "table1")):
        out = in_process(*command, "-h")
        assert "Usage: lvibra " + " ".join(command) in " ".join(out.split()), command


def test_status_goes_to_stderr_results_to_stdout(tmp_path):
    out = tmp_path / "m.json"
    result = run("cell", "export-model", "-o", str(out))
    assert result.returncode == 0 and result.stdout == "" and f"wrote {out}" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("train", "-o", "s.png", "--curve", "s.png"), "-o and --curve are the same file s.png"),
        (("simulate", "--table", "P,*;*,*", "--timeline", "t.json", "--export", "t.json"),
         "--export and --timeline are the same file t.json"),
        (("cell", "export-model", "--cell", "cell.toml", "-o", "cell.toml"), "-o cell.toml is the --cell this run reads"),
        (("cell", "export-model", "--cell", "cell.toml", "-o", "./cell.toml"), "-o cell.toml is the --cell this run reads"),
        (("cell", "export-model", "-o", "."), "give a file name, not a folder"),
        (("cell", "export-model", "-o", "sub"), "cannot write sub: it exists and is not a regular file"),
        (("plan", "--table", "P,*;*,*", "--export", "t.csv", "--solver", "policy", "--policy", "t.csv"),
         "--export t.csv is the --policy this run reads"),
    ],
)
def test_outputs_are_checked_before_any_work_and_nothing_is_lost(tmp_path, args, message):
    (tmp_path / "cell.toml").write_text(_panda_toml())
    (tmp_path / "sub").mkdir()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lvibra: error: ") and message in lines[0], result.stderr
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before


def _panda_toml() -> str:
    from lvibra.cell.spec import robots_dir

    return (robots_dir() / "panda.toml").read_text()
