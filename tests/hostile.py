"""The hostile-input corpus: bad cell files, arguments, outputs, policies and checkpoints, each
made from the shipped cell files or from a real policy by changing one thing.

A case is a name, a function that prepares its files in a folder and returns the command's
arguments, and (for a cell field) the field the message must name. :mod:`tests.test_hostile`
runs them all.
"""

from __future__ import annotations

import os
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from lvibra.cell.spec import robots_dir
from lvibra.cli.entry import main

Setup = Callable[[Path], list[str]]


@dataclass(frozen=True)
class Case:
    name: str
    setup: Setup
    field: str = ""
    """What the message must name: the field of a cell-file case, the culprit of others."""


def _snapshot(*folders: Path, shared: Path | None = None) -> dict[Path, bytes]:
    """Every file's bytes under ``folders`` and ``shared``, a folder other test workers write to
    as well: there the in-flight temporary file of another worker's atomic write (``.name.hex.tmp``,
    lvibra.io.atomic_write_bytes) comes and goes at any moment, so it is not counted."""
    out = {p: p.read_bytes() for folder in folders if folder.is_dir() for p in sorted(folder.rglob("*")) if p.is_file()}
    if shared is not None and shared.is_dir():
        for p in sorted(shared.rglob("*")):
            if not (p.name.startswith(".") and p.name.endswith(".tmp")):
                try:
                    out[p] = p.read_bytes()
                except (FileNotFoundError, IsADirectoryError):
                    pass
    return out


def _run(argv: list[str], capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exited:
        main(argv)
    return exited.value.code, capsys.readouterr().err


def assert_refused(case_name: str, argv: list[str], folder: Path, capsys, field: str = "") -> str:
    """Run the command in this process; assert it exits 2 with one ``lvibra: error:`` line
    (naming ``field`` if given) and changes no file in ``folder``, the shipped cells or the
    cache (where it may only add entries). The line, for further checks."""
    cache = Path(os.environ["LVIBRA_CACHE_DIR"])
    before = _snapshot(folder, robots_dir(), shared=cache)
    code, err = _run(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("lvibra: error: "), f"{case_name}: {code} {err}"
    assert "Traceback" not in err
    if field:
        assert field in lines[0], f"{case_name}: the message does not name {field}: {lines[0]}"
    after = _snapshot(folder, robots_dir(), shared=cache)
    changed = {p for p in before if after.get(p) != before[p]}
    assert not changed, f"{case_name}: changed {sorted(map(str, changed))}"
    new = set(after) - set(before)
    assert not new - {p for p in new if p.parent == cache}, f"{case_name}: wrote {sorted(map(str, new))}"
    return lines[0]


# --- cell files: every field of both shipped cells, one hostile value each -----------------

COMMANDS = (
    ["cell", "show"],
    ["plan", "--table", "P,T;*,PT"],
    ["simulate", "--table", "P,T;*,PT", "--humans", "6"],
    ["train", "--episodes", "1000", "-o", "{d}/p.npz"],
    ["cell", "export-model", "-o", "{d}/m.json"],
)
"""Every command reads the cell first; the cases take them in turn."""

NUMBER_VALUES = ("1e300", "-1e300", "nan", "inf", '"0.1"', "true", "[]")
VECTOR_VALUES = ("[1e300{rest}]", "[nan{rest}]", "[-inf{rest}]", "[]", "[0.1]" , '"x"', '["a"{rest}]')
COUNT_VALUES = ("0", "99", "1.5", "-1", '"2"')
COUNTS = {"grid.rows", "grid.cols", "clean.strokes"}
ANY_LENGTH = {"motion.via_heights"}
"""Lists that may hold one value."""
_LINE = re.compile(r"^(?P<key>\w+)\s*=\s*(?P<value>.*?)\s*(#.*)?$")


def cell_fields(text: str) -> list[tuple[str, int, str]]:
    """(section.key, line number, value text) of every field line of a cell file."""
    section, fields = "", []
    for i, line in enumerate(text.splitlines()):
        if line.startswith("["):
            section = line.strip("[] ")
        elif (m := _LINE.match(line)) and not line.startswith("#"):
            fields.append((f"{section}.{m['key']}" if section else m["key"], i, m["value"]))
    return fields


def _hostile_values(field: str, value: str) -> tuple[str, ...]:
    if field in COUNTS:
        return COUNT_VALUES
    if value.startswith("["):
        rest = "".join(", " + v.strip() for v in value.strip("[]").split(",")[1:])
        values = tuple(v.format(rest=rest) for v in VECTOR_VALUES)
        return tuple(v for v in values if v != "[0.1]") if field in ANY_LENGTH else values
    if value.startswith("{"):  # locked joints: a finger far outside its range, or not a number
        key = value.strip("{} ").split("=")[0].strip()
        return (f"{{ {key} = 1e6 }}", f"{{ {key} = -0.5 }}", f"{{ {key} = nan }}", f'{{ {key} = "open" }}',
                "{ no_such_joint = 0.0 }", "[0.035]")
    if field == "name":
        return ('""', "1", "[]")
    if value.startswith('"'):
        return ('""', "1", '"no/such/file.urdf"' if field.endswith(("urdf", "srdf")) else '"no_such_frame"')
    return NUMBER_VALUES


def cell_cases() -> list[Case]:
    cases = []
    for cell in ("panda", "ur5"):
        text = (robots_dir() / f"{cell}.toml").read_text()
        lines = text.splitlines()
        for field, number, value in cell_fields(text):
            for value_index, bad in enumerate(_hostile_values(field, value)):
                if field == "robot.srdf" and bad == '""':
                    continue  # no SRDF is allowed
                mutated = lines.copy()
                mutated[number] = f"{field.split('.')[-1]} = {bad}"
                command = COMMANDS[(len(cases) + value_index) % len(COMMANDS)]
                cases.append(Case(f"{cell}:{field}={bad}", _cell_setup("\n".join(mutated) + "\n", command),
                                  field.split("[")[0] if field != "name" else "name"))
    return cases


def _cell_setup(text: str, command: list[str]) -> Setup:
    def setup(d: Path) -> list[str]:
        (d / "cell.toml").write_text(text)
        return [a.format(d=d) for a in command] + ["--cell", str(d / "cell.toml")]

    return setup


def _panda_text() -> str:
    return (robots_dir() / "panda.toml").read_text()


def _write_cell(text: str) -> Setup:
    return _cell_setup(text, ["cell", "show"])


def structural_cases() -> list[Case]:
    panda = _panda_text()
    without = lambda section: re.sub(rf"^\[{section}\]\n(?:(?!\[).*\n)*", "", panda, flags=re.MULTILINE)
    simple: dict[str, Setup] = {
        "cell: empty file": _write_cell(""),
        "cell: not TOML": _write_cell("[robot\nurdf = "),
        "cell: binary": lambda d: ((d / "cell.toml").write_bytes(b"\x00\xff\xfe" * 50), ["cell", "show", "--cell", str(d / "cell.toml")])[1],
        "cell: missing [robot]": _write_cell(without("robot")),
        "cell: missing [limits]": _write_cell(without("limits")),
        "cell: missing [safety]": _write_cell(without("safety")),
        "cell: unknown section": _write_cell(panda + "\n[extra]\nx = 1\n"),
        "cell: unknown key": _write_cell(panda.replace("[grid]\n", "[grid]\nspacing = 0.1\n")),
        "cell: section is a value": _write_cell("clean = 3\n" + without("clean")),
        "cell: missing required key": _write_cell(panda.replace("pitch = 0.12", "")),
        "cell: home too short": _write_cell(panda.replace("home = [0.0, -0.785398, 0.0,", "home = [-0.785398, 0.0,")),
        "cell: home too long": _write_cell(panda.replace("home = [0.0,", "home = [0.0, 0.0,")),
        "cell: limits too short": _write_cell(panda.replace("acceleration = [15.0, ", "acceleration = [")),
        "cell: grid off the table": _write_cell(panda.replace("center = [0.5, 0.0]", "center = [0.9, 0.0]")),
        "cell: grid too big for table": _write_cell(panda.replace("pitch = 0.12", "pitch = 0.5")),
        "cell: probabilities do not add up": _write_cell(panda.replace("remove = 0.2", "remove = 0.5")),
        "cell: tick not a multiple": _write_cell(panda.replace("control_tick = 0.01 ", "control_tick = 0.0105 ")),
        "cell: grasp above approach": _write_cell(panda.replace("grasp_height = 0.015", "grasp_height = 0.2")),
        "cell: bin under the robot": _write_cell(panda.replace("position = [0.35, -0.5, 0.25]", "position = [0.0, 0.0, 0.25]")),
        "cell: pack out of reach": _write_cell(panda.replace("position = [0.35, -0.5, 0.25]", "position = [3.0, 3.0, 0.25]")),
        "cell: home in collision": _write_cell(panda.replace("base_pose = [0.0, 0.0, 0.0,", "base_pose = [0.0, 0.0, -0.5,")),
        "--cell: a folder": lambda d: ["cell", "show", "--cell", str(d)],
        "--cell: a folder named .toml": lambda d: ((d / "x.toml").mkdir(), ["cell", "show", "--cell", str(d / "x.toml")])[1],
        "--cell: no such file": lambda d: ["cell", "show", "--cell", str(d / "none.toml")],
        "--cell: no such shipped cell": lambda d: ["cell", "show", "--cell", "kuka"],
        "--cell: empty": lambda d: ["cell", "show", "--cell", ""],
        "cell: an integer of 400 digits": _write_cell(panda.replace("pitch = 0.12", "pitch = 1" + "0" * 400)),
        "cell: an integer of 5000 digits": _write_cell(panda.replace("pitch = 0.12", "pitch = 1" + "0" * 5000)),
        "cell: lists nested 3000 deep": _write_cell(panda.replace("pitch = 0.12", "pitch = " + "[" * 3000 + "]" * 3000)),
        "cell: tables nested 3000 deep": _write_cell(panda.replace("pitch = 0.12", "pitch = " + "{a=" * 3000 + "1" + "}" * 3000)),
        "cell: urdf outside robots/": _write_cell(panda.replace('urdf = "panda_description', 'urdf = "/etc/passwd"\n#')),
        "cell: urdf through ..": _write_cell(panda.replace('urdf = "panda_description', 'urdf = "../../etc/x"\n#')),
        "cell: a key with a newline": _write_cell(panda.replace("[grid]\n", '[grid]\n"spa\\ncing" = 1\n')),
        "cell: [[grid]], an array of tables": _write_cell(panda.replace("[grid]", "[[grid]]")),
        "cell: the tool frame is a joint": _write_cell(panda.replace('tool_frame = "panda_hand_tcp"', 'tool_frame = "panda_joint3"')),
        "cell: the tool frame is the world": _write_cell(panda.replace('tool_frame = "panda_hand_tcp"', 'tool_frame = "universe"')),
        "cell: the tool frame is the base": _write_cell(panda.replace('tool_frame = "panda_hand_tcp"', 'tool_frame = "panda_link0"')),
        "--cell: a name too long": lambda d: ["cell", "show", "--cell", "a" * 300],
        "--cell: a path too long": lambda d: ["cell", "show", "--cell", str(d / ("a" * 300 + ".toml"))],
        "--cell: up and into the shipped cells": lambda d: ["cell", "show", "--cell", "../robots/panda"],
        "--cell: a FIFO": lambda d: (os.mkfifo(d / "f.toml"), ["cell", "show", "--cell", str(d / "f.toml")])[1],
    }
    blamed = {
        "cell: home too short": "robot.home", "cell: home too long": "robot.home",
        "cell: limits too short": "limits.acceleration", "cell: bin under the robot": "pack.",
        "cell: missing [robot]": "[robot]", "cell: unknown key": "grid.spacing",
        "cell: grid off the table": "grid", "cell: probabilities do not add up": "humans.",
        "cell: tick not a multiple": "safety.control_tick", "cell: grasp above approach": "motion.grasp_height",
        "--cell: a folder": "is a folder", "--cell: a folder named .toml": "is a folder",
        "--cell: no such file": "does not exist", "--cell: empty": "empty",
        "cell: an integer of 400 digits": "grid.pitch", "cell: an integer of 5000 digits": "thousands of digits",
        "cell: lists nested 3000 deep": "nested", "cell: urdf outside robots/": "robot.urdf",
        "cell: urdf through ..": "robot.urdf", "--cell: a name too long": "too long",
        "--cell: a FIFO": "not a regular file", "cell: [[grid]], an array of tables": "array of tables",
        "cell: the tool frame is a joint": "robot.tool_frame", "cell: the tool frame is the world": "robot.tool_frame",
        "cell: the tool frame is the base": "robot.tool_frame", "--cell: up and into the shipped cells": "does not exist",
    }
    return [Case(name, setup, blamed.get(name, "")) for name, setup in simple.items()]


# --- arguments and outputs ------------------------------------------------------------------

def _args(*args: str) -> Setup:
    return lambda d: [a.format(d=d, cell=robots_dir() / "panda.toml") for a in args]


ARGUMENTS = {
    "no command": ("--bogus",),
    "unknown command": ("fly",),
    "unknown option": ("plan", "--table", "P,T;*,*", "--speed", "2"),
    "missing --table": ("plan",),
    "missing -o": ("train",),
    "option without value": ("plan", "--table"),
    "rows 0": ("cell", "show", "--rows", "0"),
    "rows 9": ("cell", "show", "--rows", "9"),
    "rows -1": ("cell", "show", "--rows", "-1"),
    "rows x": ("cell", "show", "--rows", "x"),
    "cols 1.5": ("cell", "show", "--cols", "1.5"),
    "rows 4 cols 4 for train": ("train", "--rows", "4", "--cols", "4", "-o", "{d}/p.npz"),
    "table empty": ("plan", "--table", ""),
    "table too few rows": ("plan", "--table", "P,T"),
    "table ragged": ("plan", "--table", "P,T;P"),
    "table bad content": ("plan", "--table", "X,*;*,*"),
    "table for another grid": ("plan", "--table", "P,*,*;*,*,*;*,*,*"),
    "table separators only": ("plan", "--table", ";;;"),
    "table huge": ("plan", "--table", ";".join([",".join(["P"] * 50)] * 50)),
    "solver unknown": ("plan", "--table", "P,T;*,*", "--solver", "magic"),
    "solver policy without file": ("plan", "--table", "P,T;*,*", "--solver", "policy"),
    "policy with exact solver": ("plan", "--table", "P,T;*,*", "--policy", "{d}/p.npz"),
    "authority unknown": ("simulate", "--table", "P,T;*,*", "--authority", "anarchy"),
    "humans -1": ("simulate", "--table", "P,T;*,*", "--humans", "-1"),
    "humans inf": ("simulate", "--table", "P,T;*,*", "--humans", "inf"),
    "humans nan": ("simulate", "--table", "P,T;*,*", "--humans", "nan"),
    "humans 1e300": ("simulate", "--table", "P,T;*,*", "--humans", "1e300"),
    "time limit 0": ("simulate", "--table", "P,T;*,*", "--time-limit", "0"),
    "time limit -5": ("simulate", "--table", "P,T;*,*", "--time-limit", "-5"),
    "time limit inf": ("simulate", "--table", "P,T;*,*", "--time-limit", "inf"),
    "time limit nan": ("simulate", "--table", "P,T;*,*", "--time-limit", "nan"),
    "seed -1": ("simulate", "--table", "P,T;*,*", "--seed", "-1"),
    "time limit 1e300": ("simulate", "--table", "P,T;*,*", "--time-limit", "1e300"),
    "episodes 0": ("train", "--episodes", "0", "-o", "{d}/p.npz"),
    "episodes -3": ("train", "--episodes", "-3", "-o", "{d}/p.npz"),
    "episodes huge": ("train", "--episodes", "2000000000000", "-o", "{d}/p.npz"),
    "envs 0": ("train", "--envs", "0", "-o", "{d}/p.npz"),
    "envs huge": ("train", "--envs", "1000000000", "-o", "{d}/p.npz"),
    "alpha -1": ("train", "--alpha", "-1", "-o", "{d}/p.npz"),
    "alpha 2": ("train", "--alpha", "2", "-o", "{d}/p.npz"),
    "alpha nan": ("train", "--alpha", "nan", "-o", "{d}/p.npz"),
    "gamma 1.5": ("train", "--gamma", "1.5", "-o", "{d}/p.npz"),
    "gamma nan": ("train", "--gamma", "nan", "-o", "{d}/p.npz"),
    "gamma -0.1": ("train", "--gamma", "-0.1", "-o", "{d}/p.npz"),
    "reward unknown": ("train", "--reward", "money", "-o", "{d}/p.npz"),
    "resume without checkpoint": ("train", "--resume", "-o", "{d}/p.npz"),
    "-o a folder": ("train", "-o", "{d}"),
    "-o .": ("train", "-o", "."),
    "-o empty": ("train", "-o", ""),
    "-o in a missing folder": ("train", "-o", "{d}/no/p.npz"),
    "-o under a file": ("train", "-o", "{d}/cell.toml/p.npz"),
    "-o a name too long": ("train", "-o", "{d}/" + "p" * 300 + ".npz"),
    "-o in a folder with a newline": ("train", "-o", "{d}/no\nsuch/p.npz"),
    "--export a name too long": ("plan", "--table", "P,T;*,PT", "--export", "{d}/" + "x" * 300 + ".json"),
    "--cell is the lock of -o": ("train", "--cell", "{d}/t.npz.lock", "-o", "{d}/t.npz"),
    "--cell is the checkpoint of -o": ("train", "--cell", "{d}/u.npz.checkpoint.npz", "-o", "{d}/u.npz"),
    "the checkpoint of -o is a folder": ("train", "-o", "{d}/q.npz"),
    "the lock of -o is the user's file": ("train", "-o", "{d}/r.npz"),
    "the lock of -o is a link": ("train", "-o", "{d}/s.npz"),
    "-o a device": ("cell", "export-model", "-o", "/dev/null"),
    "-o onto the cell file": ("cell", "export-model", "--cell", "{d}/cell.toml", "-o", "{d}/cell.toml"),
    "--curve same as -o": ("train", "-o", "{d}/s.png", "--curve", "{d}/s.png"),
    "--curve not png": ("train", "-o", "{d}/p.npz", "--curve", "{d}/c.jpg"),
    "--timeline same as --export": ("simulate", "--table", "P,T;*,*", "--timeline", "{d}/t.json", "--export", "{d}/t.json"),
    "--gantt not png": ("simulate", "--table", "P,T;*,*", "--gantt", "{d}/g.svg"),
    "--export unknown format": ("plan", "--table", "P,T;*,*", "--export", "{d}/x.xyz"),
    "--export a folder": ("plan", "--table", "P,T;*,*", "--export", "{d}/"),
    "--trajectories same as -o": ("cell", "export-model", "-o", "{d}/m.json", "--trajectories", "{d}/m.json"),
    "--timeline in a missing folder": ("simulate", "--table", "P,T;*,*", "--timeline", "{d}/none/t.json"),
    "paper table1 episodes 0": ("paper", "table1", "--episodes", "0"),
    "paper table1 episodes -1": ("paper", "table1", "--episodes", "-1"),
}


def argument_cases() -> list[Case]:
    def setup(args: tuple[str, ...]) -> Setup:
        def prepare(d: Path) -> list[str]:
            (d / "cell.toml").write_text(_panda_text())
            (d / "p.npz").write_bytes(b"the user's policy")  # must survive every case
            (d / "t.npz.lock").write_text(_panda_text())  # cell files where a lock, a checkpoint would go
            (d / "u.npz.checkpoint.npz").write_text(_panda_text())
            (d / "q.npz.checkpoint.npz").mkdir()
            (d / "r.npz.lock").write_text("the user's notes\n")
            (d / "s.npz.lock").symlink_to(d / "target.txt")
            return _args(*args)(d)
        return prepare

    return [Case(f"args: {name}", setup(args)) for name, args in ARGUMENTS.items()]


# --- policy files and checkpoints, damaged from real ones -----------------------------------

def _rewrite_npz(source: Path, target: Path, change: Callable[[dict[str, bytes]], None]) -> None:
    with zipfile.ZipFile(source) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    change(entries)
    with zipfile.ZipFile(target, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)


def _npy(array) -> bytes:
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _meta_change(key: str, value) -> Callable[[dict[str, bytes]], None]:
    def change(entries: dict[str, bytes]) -> None:
        import io
        import json

        import numpy as np

        meta = json.loads(str(np.load(io.BytesIO(entries["meta.npy"]))))
        if value is None:
            del meta[key]
        else:
            meta[key] = value
        entries["meta.npy"] = _npy(np.array(json.dumps(meta)))
    return change


def _array_change(name: str, make) -> Callable[[dict[str, bytes]], None]:
    def change(entries: dict[str, bytes]) -> None:
        import io

        import numpy as np

        entries[f"{name}.npy"] = _npy(make(np.load(io.BytesIO(entries[f"{name}.npy"]))))
    return change


def _drop(name: str) -> Callable[[dict[str, bytes]], None]:
    return lambda entries: entries.pop(f"{name}.npy")


def policy_damages() -> dict[str, Callable]:
    import numpy as np

    nan = lambda q: np.full_like(q, np.nan)
    return {
        "truncated": lambda src, dst: dst.write_bytes(src.read_bytes()[: len(src.read_bytes()) // 2]),
        "empty": lambda src, dst: dst.write_bytes(b""),
        "garbage": lambda src, dst: dst.write_bytes(b"PK\x03\x04" + b"\x00" * 200),
        "a text file": lambda src, dst: dst.write_text("greedy = [0, 1]\n"),
        "no meta": lambda src, dst: _rewrite_npz(src, dst, _drop("meta")),
        "no q": lambda src, dst: _rewrite_npz(src, dst, _drop("q")),
        "no greedy": lambda src, dst: _rewrite_npz(src, dst, _drop("greedy")),
        "meta not JSON": lambda src, dst: _rewrite_npz(src, dst, lambda e: e.update({"meta.npy": _npy(np.array("{oops"))})),
        "meta rows a string": lambda src, dst: _rewrite_npz(src, dst, _meta_change("rows", "2")),
        "meta rows 0": lambda src, dst: _rewrite_npz(src, dst, _meta_change("rows", 0)),
        "meta cols 3": lambda src, dst: _rewrite_npz(src, dst, _meta_change("cols", 3)),
        "meta reward unknown": lambda src, dst: _rewrite_npz(src, dst, _meta_change("reward", "money")),
        "meta digest changed": lambda src, dst: _rewrite_npz(src, dst, _meta_change("cell_digest", "0" * 64)),
        "meta format other": lambda src, dst: _rewrite_npz(src, dst, _meta_change("format", "other-9")),
        "meta without n_states": lambda src, dst: _rewrite_npz(src, dst, _meta_change("n_states", None)),
        "meta n_states a float": lambda src, dst: _rewrite_npz(src, dst, _meta_change("n_states", 1536.5)),
        "meta extra key": lambda src, dst: _rewrite_npz(src, dst, _meta_change("colour", "blue")),
        "q all NaN": lambda src, dst: _rewrite_npz(src, dst, _array_change("q", nan)),
        "q +inf": lambda src, dst: _rewrite_npz(src, dst, _array_change("q", lambda q: np.where(np.isfinite(q), np.inf, q))),
        "q wrong shape": lambda src, dst: _rewrite_npz(src, dst, _array_change("q", lambda q: q[:-1])),
        "q strings": lambda src, dst: _rewrite_npz(src, dst, _array_change("q", lambda q: q.astype(str))),
        "greedy out of range": lambda src, dst: _rewrite_npz(src, dst, _array_change("greedy", lambda g: g * 0 + 99)),
        "greedy negative": lambda src, dst: _rewrite_npz(src, dst, _array_change("greedy", lambda g: g * 0 - 1)),
        "greedy floats": lambda src, dst: _rewrite_npz(src, dst, _array_change("greedy", lambda g: g + 0.5)),
        "greedy wrong length": lambda src, dst: _rewrite_npz(src, dst, _array_change("greedy", lambda g: g[:10])),
    }
