"""Replay: what the browser replay shows, gathered from a run, a plan or the files they wrote.

A replay is the arms' joint motion (one track per arm, on one time base), the table's content
from each moment on, a caption per agent (what it does from when to when) and the people's
capsules. It is built from a simulation (:func:`replay_of_sim`), from a
plan (:func:`replay_of_plan`), or read back from a timeline or trajectory file
(:func:`read_replay`); :func:`lvibra.viz.html.write_replay_html` draws it.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.cell.grid import Grid
from lvibra.cell.layout import ActionKind
from lvibra.cell.shared import SharedCellSpec, load_any_cell
from lvibra.cell.spec import CellSpec
from lvibra.cell.table import TableState
from lvibra.errors import LvibraError, TimelineFormatError, TrajectoryFormatError
from lvibra.io import dumps_json
from lvibra.motion.model import MotionModel
from lvibra.motion.trajectory import Trajectory, read_trajectories, read_trajectory
from lvibra.sim.result import SimResult
from lvibra.sim.timeline import ArmTrack, Event, EventKind, HumanTrack, Timeline
from lvibra.society.workers import WORKERS
from lvibra.task.play import Plan

COLLISION = "collision"
"""The collision agent (one for every arm of a cell; see :mod:`lvibra.society.authority`)."""
PEOPLE = "people"
"""The caption row of the people (they come one at a time; each caption names the person)."""
ARM_ROW = "arm"
"""The caption row of a plan, which has no society: the arm's own segments."""


def sample_at(times: np.ndarray | list[float], t: float) -> int:
    """The index of the last sample at or before ``t`` [s] (the first one before them all)."""
    return max(int(np.searchsorted(times, t + 1e-9, side="right")) - 1, 0)


@dataclass(frozen=True)
class Caption:
    """What one agent does from ``t0`` to ``t1`` [s]."""

    row: str
    t0: float
    t1: float
    text: str


@dataclass(frozen=True)
class Replay:
    """Everything a replay shows, on one time base from 0 to :attr:`duration` [s]."""

    cells: tuple[CellSpec, ...]
    """Each arm's cell (one per arm; they share the table and the grid)."""
    arms: tuple[ArmTrack, ...]
    """Each arm's joint positions over time, in the order of :attr:`cells`."""
    tables: tuple[tuple[float, TableState], ...]
    """The table's content from each time [s] on, in time order, the first at 0."""
    captions: tuple[Caption, ...]
    rows: tuple[str, ...]
    """The caption rows (agents) in the order shown."""
    humans: tuple[HumanTrack, ...] = ()
    title: str = ""
    offset: float = 0.0
    """The run's time at the replay's 0 [s] (a clip's start), for the time shown."""

    def __post_init__(self) -> None:
        if len(self.cells) != len(self.arms) or not self.arms:
            raise LvibraError(f"a replay needs one cell per arm; got {len(self.cells)} cells, {len(self.arms)} arms")
        if not self.tables or self.tables[0][0] > 0:
            raise LvibraError("a replay needs the table at t = 0 s")

    @property
    def duration(self) -> float:
        """The last arm sample, caption or human sample [s]."""
        ends = [float(a.t[-1]) for a in self.arms if len(a.t)]
        ends += [c.t1 for c in self.captions] + [h.t[-1] for h in self.humans if h.t]
        return max(ends, default=0.0)

    def table_at(self, t: float) -> TableState:
        """The table's content at time ``t`` [s]."""
        return self.tables[sample_at([s for s, _ in self.tables], t)][1]

    def clip(self, start: float, end: float | None = None) -> Replay:
        """The part from ``start`` to ``end`` [s] (default: the end), its time starting at 0."""
        end = self.duration if end is None else end
        if not 0 <= start < end:
            raise LvibraError(f"a clip from {start:g} s to {end:g} s: give 0 <= start < end (the replay lasts "
                              f"{self.duration:g} s)")

        def window(t: np.ndarray) -> np.ndarray:  # the samples inside, and the one before start
            i = max(int(np.searchsorted(t, start, side="right")) - 1, 0)
            return np.arange(i, int(np.searchsorted(t, end, side="right")))

        arms = []
        for a in self.arms:
            rows = window(a.t)
            arms.append(ArmTrack(a.name, a.joint_names, np.maximum(a.t[rows] - start, 0.0), a.q[rows]))
        tables = [(0.0, self.table_at(start))] + [(t - start, s) for t, s in self.tables if start < t <= end]
        captions = [Caption(c.row, max(c.t0, start) - start, min(c.t1, end) - start, c.text)
                    for c in self.captions if c.t1 > start and c.t0 < end]
        humans = []
        for h in self.humans:
            keep = [k for k, t in enumerate(h.t) if start <= t <= end]
            if keep:
                track = HumanTrack(h.id, [h.t[k] - start for k in keep])
                track.capsules = {n: (r, [a[k] for k in keep], [b[k] for k in keep]) for n, (r, a, b) in h.capsules.items()}
                humans.append(track)
        return Replay(self.cells, tuple(arms), tuple(tables), tuple(captions), self.rows, tuple(humans), self.title,
                      self.offset + start)

    def captions_at(self, t: float) -> dict[str, str]:
        """Every row's caption at time ``t`` [s] ("" where the agent does nothing then)."""
        out = dict.fromkeys(self.rows, "")
        for c in self.captions:
            if c.t0 <= t < c.t1:
                out[c.row] = c.text
        return out


def _tables_of(timeline: Timeline, start: TableState) -> tuple[tuple[float, TableState], ...]:
    """The table at 0 and after every world update (the camera's or an agent's)."""
    out = [(0.0, start)]
    for i, e in enumerate(timeline.events):
        if e.kind is EventKind.WORLD_UPDATE:
            with _event(i, e):
                table = TableState.parse(_text(e.detail["table"]), start.rows, start.cols)
            if out[-1][0] == e.t:
                out[-1] = (e.t, table)
            else:
                out.append((e.t, table))
    return tuple(out)


def _text(value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{value!r} is not a string")
    return value


@contextlib.contextmanager
def _event(i: int, e: Event) -> Iterator[None]:
    """Name the event whose details are not what lvibra writes."""
    try:
        yield
    except (KeyError, TypeError, ValueError, LvibraError) as exc:
        what = f"no {exc}" if isinstance(exc, KeyError) else str(exc)
        raise TimelineFormatError(f"timeline event {i} ({e.kind.value} at {e.t:g} s): {what}; expected the events "
                                  "`lvibra simulate --timeline` writes") from None


def _captions_of(timeline: Timeline, end: float) -> tuple[list[Caption], list[str]]:
    """Each agent's doing over time, read from its events: a worker's job (and whether the
    collision agent has taken the arm from it), the collision agent's stops and slow-downs,
    each person's walk, reach and deed."""
    open_: dict[str, tuple[float, str]] = {}
    jobs: dict[str, str] = {}
    out: list[Caption] = []
    rows: list[str] = []

    def say(row: str, t: float, text: str) -> None:
        if row not in rows:
            rows.append(row)
        if row in open_:
            t0, said = open_.pop(row)
            if t > t0 and said:
                out.append(Caption(row, t0, t, said))
        open_[row] = (t, text)

    for i, e in enumerate(timeline.events):
        with _event(i, e):
            _caption(e, jobs, say)
    for row in list(open_):
        say(row, end, "")
    return out, rows


def _caption(e: Event, jobs: dict[str, str], say: Callable[[str, float, str], None]) -> None:
    """What event ``e`` says of its agent's doing (``jobs``: each worker's job under way)."""
    d, agent = e.detail, e.agent
    if agent == COLLISION and d.get("arm"):  # the collision agent watches every arm: a row each
        agent = f"{COLLISION}.{_text(d['arm'])}"
    if e.kind is EventKind.ACTION_START:
        jobs[agent] = f"{_text(d['action'])} {_text(d.get('cell', ''))}".strip()
        say(agent, e.t, jobs[agent])
    elif e.kind is EventKind.ACTION_END:
        jobs.pop(agent, None)
        say(agent, e.t, "")
    elif e.kind is EventKind.PREEMPT and agent in jobs:
        say(agent, e.t, f"{jobs[agent]}: arm taken by {d.get('by', 'a higher authority')}")
    elif e.kind in (EventKind.REPLAN, EventKind.DIVERT) and agent in jobs:
        say(agent, e.t, jobs[agent] if e.kind is EventKind.REPLAN else f"{jobs[agent]}: given up")
    elif e.kind is EventKind.BRAKE:
        say(agent, e.t, f"stops the arm: d {float(d['separation_m']):.2f} m, S_p {float(d['protective_m']):.2f} m")
    elif e.kind is EventKind.RESUME:
        say(agent, e.t, "")
    elif e.kind is EventKind.SPEED:  # the collision agent's (separation_m None: back to 1 at rest)
        slow = float(d["override"]) < 1
        say(agent, e.t, f"slows the arm to {100 * float(d['override']):.0f} %" if slow else "")
    elif e.kind is EventKind.HUMAN_ENTER:
        deed = _text(d["deed"])
        why = "to take away what lies there" if deed == "remove" else f"to put down {deed}"
        say(PEOPLE, e.t, f"person {int(d['id'])} walks to {_text(d['cell'])} {why}")
    elif e.kind is EventKind.HUMAN_STOP:
        say(PEOPLE, e.t, f"person {int(d['id'])} stops {float(d['out_m']):.2f} m short of the edge: an arm in the way")
    elif e.kind is EventKind.HUMAN_REACH:
        does = f"reaches into {_text(d['cell'])}" if d.get("reaches") else "waits at the edge"
        say(PEOPLE, e.t, f"person {int(d['id'])} {does}")
    elif e.kind is EventKind.HUMAN_DEED:
        deed, cell = _text(d["deed"]), _text(d["cell"])
        done = f"took away what lay at {cell}" if deed == "remove" else f"put down {deed} at {cell}"
        say(PEOPLE, e.t, f"person {int(d['id'])} {done}, walks away")
    elif e.kind is EventKind.HUMAN_LEAVE:
        say(PEOPLE, e.t, "")


def _ordered(rows: list[str], arms: tuple[str, ...]) -> tuple[str, ...]:
    """Every agent of the society, whether or not it acted: the collision agent first, then the
    workers (by arm), then the people's row where people came."""
    society = [COLLISION] if arms == ("",) else [f"{COLLISION}.{a}" for a in arms]
    society += [f"{w}.{a}" if a else w for a in arms for w in WORKERS]
    return tuple(society + sorted(r for r in rows if r not in society))  # the people's row, where they came


def replay_of_timeline(cells: tuple[CellSpec, ...], timeline: Timeline, start: TableState, title: str = "") -> Replay:
    """The replay of a simulated run from its timeline (which holds the arm tracks)."""
    arms = tuple(timeline.arms)
    if len(arms) != len(cells):
        raise TimelineFormatError(
            f"the timeline has {len(arms)} arm track(s) but the cell has {len(cells)} arm(s); replay a timeline "
            "written by this version of lvibra simulate --timeline, with its own cell")
    for cell, arm in zip(cells, arms):
        _check_joints(cell, arm.joint_names, "timeline")
        if not len(arm.t):
            raise TimelineFormatError(f"the timeline's track of arm {arm.name!r} has no sample")
    end = max(float(a.t[-1]) for a in arms)
    captions, rows = _captions_of(timeline, end)
    title = title or f"{cells[0].name.split('.')[0]} {start.rows}x{start.cols} [{start}]"
    return Replay(cells, arms, _tables_of(timeline, start), tuple(captions), _ordered(rows, tuple(a.name for a in arms)),
                  tuple(timeline.humans), title)


def _as_written(timeline: Timeline) -> Timeline:
    """The timeline as its JSON file holds it (floats rounded), so that a run's ``--html``
    and the replay of its ``--timeline`` are the same page, byte for byte."""
    return Timeline.from_dict(json.loads(dumps_json(timeline.to_dict())))


def replay_of_sim(result: SimResult, start: TableState, title: str = "") -> Replay:
    """The replay of a simulation (``lvibra simulate``) that started from ``start``."""
    cells = tuple(scene.spec for scene in result.scene.scenes)
    return replay_of_timeline(cells, _as_written(result.timeline), start, title)


def replay_of_paths(cells: tuple[CellSpec, ...], trajectories: tuple[Trajectory, ...], start: TableState,
                    names: tuple[str, ...] = ("",), title: str = "") -> Replay:
    """The replay of the arms' trajectories (one per cell, named ``names``) from ``start``:
    the table changes where their assemble and clean segments do (what the arms themselves
    do; a trajectory does not know what people did: replay the timeline for that)."""
    layout = Grid.from_spec(cells[0]).layout
    captions, effects, tracks = [], [], []
    for cell, trajectory, name in zip(cells, trajectories, names, strict=True):
        _check_joints(cell, trajectory.joint_names, "trajectory")
        captions += [Caption(name or ARM_ROW, s.t0, s.t1, s.label) for s in trajectory.segments]
        effects += _job_effects(trajectory)
        tracks.append(ArmTrack(name, trajectory.joint_names, trajectory.t, trajectory.q))
    tables = [(0.0, start)]
    for t, kind, where in sorted(effects):
        if where in layout.cell_names:
            action = layout.assemble_action if kind is ActionKind.ASSEMBLE else layout.clean_action
            table = layout.apply(layout.location_of(layout.cell_names.index(where)), tables[-1][1], action).table
            if table != tables[-1][1]:  # a failed attempt, a clean of a clean cell: nothing changes
                tables.append((t, table))
    rows = tuple(n or ARM_ROW for n in names)
    return Replay(tuple(cells), tuple(tracks), tuple(tables), tuple(captions), rows, (), title)


INTERRUPTIONS = ("brake: ", "hold: ", "divert: ")
"""Labels of the stretches that stop a job on the way, followed by the job's label."""


def _job_of(label: str) -> str:
    """The job a segment belongs to: ``"clean c0"`` for ``"clean c0: wipe"`` and for
    ``"brake: clean c0"``."""
    for prefix in INTERRUPTIONS:
        label = label.removeprefix(prefix)
    return label.split(":")[0]


def _job_effects(trajectory: Trajectory) -> list[tuple[float, ActionKind, str]]:
    """Where the trajectory's own jobs change the table, read from its segments' labels (so
    JSON, CSV and MCAP alike): a clean where its last stretch ends (its brakes and holds are
    its own: the society takes it as done when its hold ends), an assemble when its grasp
    ends (the piece leaves the table), or where it ends when it has no grasp; (t [s], kind,
    cell)."""
    segments = trajectory.segments
    out: list[tuple[float, ActionKind, str]] = []
    for k, s in enumerate(segments):
        job = _job_of(s.label)
        words = job.split()
        if len(words) != 2 or words[0] not in (ActionKind.CLEAN, ActionKind.ASSEMBLE):
            continue
        kind, cell = ActionKind(words[0]), words[1]
        last = k + 1 == len(segments) or _job_of(segments[k + 1].label) != job
        grasps = any(g.label == f"{job}: grasp" for g in segments)
        if (kind is ActionKind.CLEAN and last) or (kind is ActionKind.ASSEMBLE and (
                s.label == f"{job}: grasp" or (last and not grasps))):
            out.append((s.t1, kind, cell))
    return out


def replay_of_plan(spec: CellSpec, model: MotionModel, plan: Plan, title: str = "") -> Replay:
    """The replay of a one-arm plan: its executed trajectory from the plan's start table."""
    return replay_of_paths((spec,), (plan.trajectory(model),), plan.start, title=title)


def _check_joints(spec: CellSpec, names: tuple[str, ...], what: str) -> None:
    from lvibra.kinematics.robot import Robot

    expected = tuple(Robot(spec).joint_names)
    if tuple(names) != expected:
        raise LvibraError(
            f"the {what}'s joints ({', '.join(names)}) are not those of cell {spec.name!r} "
            f"({', '.join(expected)}); give the cell it was made on with --cell")


def read_replay(path: Path | str, cell: str | None = None, rows: int | None = None, cols: int | None = None,
                table: str | None = None) -> Replay:
    """The replay of a timeline JSON (``simulate --timeline``) or a trajectory file (``plan``
    or ``simulate --export``: JSON, CSV or MCAP; a two-arm cell's MCAP holds both arms). A timeline names its cell and grid; ``cell``,
    ``rows`` and ``cols`` override them (without them, the cell must be the run's: the same
    digest). A trajectory needs ``table``, the start table (and
    ``cell``/``rows``/``cols`` unless it was made on the default cell and grid)."""
    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise LvibraError(f"{path} {what}; give a timeline JSON (lvibra simulate --timeline) or a trajectory "
                          "file (plan or simulate --export: .json, .csv or .mcap)")
    data = _read_json(path) if path.suffix.lower() == ".json" else None
    if isinstance(data, dict) and "events" in data:
        timeline = Timeline.from_dict(data)
        header = timeline.cell
        spec = load_any_cell(cell or header.get("cell") or "panda", rows or header.get("rows"),
                             cols or header.get("cols"))
        if cell is None and rows is None and cols is None and header.get("digest", spec.digest()) != spec.digest():
            raise TimelineFormatError(
                f"cell {header.get('cell')!r} is not the one of the run in {path.name} (its geometry, robot or limits "
                "changed since: the digests differ); replay with the cell file of the run, or give --cell to draw "
                "the run on this one")
        cells = spec.arm_cells if isinstance(spec, SharedCellSpec) else (spec,)
        start = _start_table(timeline, spec.grid.rows, spec.grid.cols, table)
        return replay_of_timeline(cells, timeline, start)
    spec = load_any_cell(cell or "panda", rows, cols)
    if table is None:
        raise LvibraError(f"{path.name} is a trajectory: give its start table with --table, e.g. --table \"PT,T;P,*\"")
    start = TableState.parse(table, spec.grid.rows, spec.grid.cols)
    title = f"{path.name}: {spec.name}"
    if isinstance(spec, SharedCellSpec):
        if path.suffix.lower() != ".mcap":
            raise LvibraError(f"{path.name}: a cell of several arms replays from its MCAP export (--export F.mcap), its "
                              "timeline (simulate --timeline), or with --html on plan and simulate")
        paths = read_trajectories(path)
        if sorted(paths) != sorted(spec.arm_names):
            raise LvibraError(f"{path.name} holds the arms {sorted(paths)}, cell {spec.name!r} has {list(spec.arm_names)}; "
                              "give the cell it was made on with --cell")
        return replay_of_paths(spec.arm_cells, tuple(paths[a] for a in spec.arm_names), start, spec.arm_names, title)
    trajectory = Trajectory.from_dict(data) if isinstance(data, dict) else read_trajectory(path)  # JSON read once
    return replay_of_paths((spec,), (trajectory,), start, title=title)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TrajectoryFormatError(f"{path}: cannot read it as JSON: {exc}") from None


def _start_table(timeline: Timeline, rows: int, cols: int, table: str | None) -> TableState:
    if table is not None:
        return TableState.parse(table, rows, cols)
    for e in timeline.events:
        if e.kind is EventKind.WORLD_UPDATE:
            return TableState.parse(str(e.detail["table"]), rows, cols)
    raise TimelineFormatError("the timeline has no world_update event: give the start table with --table")
