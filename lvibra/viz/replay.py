"""Replay: what the browser replay shows, gathered from a run, a plan or the files they wrote.

A replay is the arms' joint motion (one track per arm, on one time base), the table's content
from each moment on, a caption per agent (what it does from when to when) and the people's
capsules. It is built from a simulation (:func:`replay_of_sim`, :func:`replay_of_team`), from a
plan (:func:`replay_of_plan`), or read back from a timeline or trajectory file
(:func:`read_replay`); :func:`lvibra.viz.html.write_replay_html` draws it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lvibra.cell.layout import ActionKind, cell_name
from lvibra.cell.shared import SharedCellSpec, load_any_cell
from lvibra.cell.spec import CellSpec
from lvibra.cell.table import TableState, after_assemble, after_clean
from lvibra.errors import LvibraError, TimelineFormatError, TrajectoryFormatError
from lvibra.io import dumps_json
from lvibra.learning.plan import Plan
from lvibra.motion.model import MotionModel
from lvibra.motion.trajectory import Trajectory, read_trajectory
from lvibra.sim.result import SimResult
from lvibra.sim.team_result import TeamResult
from lvibra.sim.timeline import ArmTrack, EventKind, HumanTrack, Timeline

ARM_ROW = "arm"
"""The caption row of a plan, which has no society: the arm's own segments."""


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
        times = [s for s, _ in self.tables]
        return self.tables[max(0, int(np.searchsorted(times, t + 1e-9, side="right")) - 1)][1]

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
    for e in timeline.events:
        if e.kind is EventKind.WORLD_UPDATE:
            table = TableState.parse(str(e.detail["table"]), start.rows, start.cols)
            if out[-1][0] == e.t:
                out[-1] = (e.t, table)
            else:
                out.append((e.t, table))
    return tuple(out)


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

    for e in timeline.events:
        d, agent = e.detail, e.agent
        arm = f" ({d['arm']})" if d.get("arm") else ""
        if e.kind is EventKind.ACTION_START:
            jobs[agent] = f"{d['action']} {d.get('cell', '')}".strip()
            say(agent, e.t, jobs[agent])
        elif e.kind is EventKind.ACTION_END:
            jobs.pop(agent, None)
            say(agent, e.t, "")
        elif e.kind is EventKind.PREEMPT and agent in jobs:
            say(agent, e.t, f"{jobs[agent]}: arm taken by {d.get('by', 'a higher authority')}")
        elif e.kind in (EventKind.REPLAN, EventKind.DIVERT) and agent in jobs:
            say(agent, e.t, jobs[agent] if e.kind is EventKind.REPLAN else f"{jobs[agent]}: given up")
        elif e.kind is EventKind.BRAKE:
            say(agent, e.t, f"stops the arm{arm}: d {d['separation_m']:.2f} m, S_p {d['protective_m']:.2f} m")
        elif e.kind is EventKind.RESUME:
            say(agent, e.t, "")
        elif e.kind is EventKind.SPEED and "separation_m" in d:
            slow = float(d["override"]) < 1
            say(agent, e.t, f"slows the arm{arm} to {100 * float(d['override']):.0f} %" if slow else "")
        elif e.kind is EventKind.HUMAN_ENTER:
            say(f"person {d['id']}", e.t, f"walks to {d['cell']} ({d['deed']})")
        elif e.kind is EventKind.HUMAN_REACH:
            say(f"person {d['id']}", e.t, f"reaches into {d['cell']}" if d.get("reaches") else "waits at the edge")
        elif e.kind is EventKind.HUMAN_DEED:
            say(f"person {d['id']}", e.t, f"{d['deed']} at {d['cell']}, walks away")
        elif e.kind is EventKind.HUMAN_LEAVE:
            say(f"person {d['id']}", e.t, "")
    for row in list(open_):
        say(row, end, "")
    return out, rows


def _ordered(rows: list[str]) -> tuple[str, ...]:
    """Collision first, then the workers (by arm), then the people."""
    def key(row: str) -> tuple[int, str]:
        return (0 if row == "collision" else 2 if row.startswith("person") else 1, row)
    return tuple(sorted(rows, key=key))


def replay_of_timeline(cells: tuple[CellSpec, ...], timeline: Timeline, start: TableState, title: str = "") -> Replay:
    """The replay of a simulated run from its timeline (which holds the arm tracks)."""
    arms = tuple(timeline.arms)
    if len(arms) != len(cells):
        raise TimelineFormatError(
            f"the timeline has {len(arms)} arm track(s) but the cell has {len(cells)} arm(s); replay a timeline "
            "written by this version of lvibra simulate --timeline, with its own cell")
    for cell, arm in zip(cells, arms):
        _check_joints(cell, arm.joint_names, "timeline")
    end = max(float(a.t[-1]) for a in arms)
    captions, rows = _captions_of(timeline, end)
    return Replay(cells, arms, _tables_of(timeline, start), tuple(captions), _ordered(rows),
                  tuple(timeline.humans), title)


def _as_written(timeline: Timeline) -> Timeline:
    """The timeline as its JSON file holds it (floats rounded), so that a run's ``--html``
    and the replay of its ``--timeline`` are the same page, byte for byte."""
    return Timeline.from_dict(json.loads(dumps_json(timeline.to_dict())))


def replay_of_sim(spec: CellSpec, result: SimResult, start: TableState, title: str = "") -> Replay:
    """The replay of a one-arm ``lvibra simulate`` run."""
    return replay_of_timeline((spec,), _as_written(result.timeline), start, title)


def replay_of_team(spec: SharedCellSpec, result: TeamResult, start: TableState, title: str = "") -> Replay:
    """The replay of a two-arm ``lvibra simulate`` run."""
    return replay_of_timeline(spec.arm_cells, _as_written(result.timeline), start, title)


def replay_of_paths(cells: tuple[CellSpec, ...], trajectories: tuple[Trajectory, ...], start: TableState,
                    names: tuple[str, ...] = ("",), title: str = "") -> Replay:
    """The replay of the arms' trajectories (one per cell, named ``names``) from ``start``:
    the table changes where their assemble and clean segments do (what the arms themselves
    do; a trajectory does not know what people did: replay the timeline for that)."""
    cell_names = [cell_name(i) for i in range(start.rows * start.cols)]
    captions, effects, tracks = [], [], []
    for cell, trajectory, name in zip(cells, trajectories, names, strict=True):
        _check_joints(cell, trajectory.joint_names, "trajectory")
        captions += [Caption(name or ARM_ROW, s.t0, s.t1, s.label) for s in trajectory.segments]
        effects += _job_effects(trajectory)
        tracks.append(ArmTrack(name, trajectory.joint_names, trajectory.t, trajectory.q))
    tables = [(0.0, start)]
    for t, kind, cell in sorted(effects):
        if cell in cell_names:
            cells_now = list(tables[-1][1].cells)
            i = cell_names.index(cell)
            cells_now[i] = after_assemble(cells_now[i]) if kind is ActionKind.ASSEMBLE else after_clean(cells_now[i])
            tables.append((t, TableState(start.rows, start.cols, tuple(cells_now))))
    rows = tuple(n or ARM_ROW for n in names)
    return Replay(tuple(cells), tuple(tracks), tuple(tables), tuple(captions), rows, (), title)


def _job_effects(trajectory: Trajectory) -> list[tuple[float, ActionKind, str]]:
    """Where the trajectory's own jobs change the table: a clean when its last stretch ends,
    an assemble when its grasp ends (the piece leaves the table), (t [s], kind, cell)."""
    out: list[tuple[float, ActionKind, str]] = []
    segments = trajectory.segments
    for k, s in enumerate(segments):
        job = s.label.split(":")[0]
        last = k + 1 == len(segments) or segments[k + 1].label.split(":")[0] != job
        if s.action == ActionKind.CLEAN and last:
            out.append((s.t1, ActionKind.CLEAN, s.start))
        elif s.action == ActionKind.ASSEMBLE and (s.label.endswith(": grasp") or last and ": grasp" not in s.label
                                                  and not any(g.label == f"{job}: grasp" for g in segments)):
            out.append((s.t1, ActionKind.ASSEMBLE, s.start))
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
    or ``simulate --export``, JSON or CSV). A timeline names its cell and grid; ``cell``,
    ``rows`` and ``cols`` override them. A trajectory needs ``table``, the start table (and
    ``cell``/``rows``/``cols`` unless it was made on the default cell and grid)."""
    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise LvibraError(f"{path} {what}; give a timeline JSON (lvibra simulate --timeline) or a trajectory "
                          "file (plan or simulate --export, .json or .csv)")
    data = _read_json(path) if path.suffix.lower() == ".json" else None
    if isinstance(data, dict) and "events" in data:
        timeline = Timeline.from_dict(data)
        header = timeline.cell
        spec = load_any_cell(cell or header.get("cell") or "panda", rows or header.get("rows"),
                             cols or header.get("cols"))
        cells = spec.arm_cells if isinstance(spec, SharedCellSpec) else (spec,)
        start = _start_table(timeline, spec.grid.rows, spec.grid.cols, table)
        return replay_of_timeline(cells, timeline, start, f"{path.name}: {spec.name}")
    trajectory = read_trajectory(path)
    spec = load_any_cell(cell or "panda", rows, cols)
    if isinstance(spec, SharedCellSpec):
        raise LvibraError(f"{path.name} is one arm's trajectory; a two-arm cell replays from its timeline "
                          "(lvibra simulate --cell ... --timeline FILE.json) or with --html")
    if table is None:
        raise LvibraError(f"{path.name} is a trajectory: give its start table with --table, e.g. --table \"PT,T;P,*\"")
    return replay_of_paths((spec,), (trajectory,), TableState.parse(table, spec.grid.rows, spec.grid.cols),
                           title=f"{path.name}: {spec.name}")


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
