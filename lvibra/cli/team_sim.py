"""``lvibra simulate`` on a cell of several arms."""

from __future__ import annotations

from pathlib import Path

from lvibra.cli.app import Outputs, SimulateRun, count, echo, status
from lvibra.cli.team import check_team_export, export_team
from lvibra.io import dumps_json
from lvibra.learning.modes import Solver
from lvibra.society.authority import Authority


def simulate_team_command(cell: str, rows: int | None, cols: int | None, run: SimulateRun, outputs: Outputs,
                          cache: bool) -> None:
    """Both arms' societies on one table: under fixed authority each arm follows VIBRA's order
    (the ``fixed`` rule), under dynamic authority its control agent plays ``--policy`` (greedy,
    or a two-arm policy file from ``lvibra train``)."""
    from lvibra.cell.shared import load_shared_cell
    from lvibra.cell.table import TableState
    from lvibra.learning.solvers.team_plan import fixed, greedy
    from lvibra.sim.cell_scene import CellScene
    from lvibra.sim.game import simulate_team
    from lvibra.task.build import build_team
    from lvibra.task.play import Chooser

    authority, policy, humans, seed = Authority(run.authority), run.policy, run.humans, run.seed
    export, timeline, gantt = outputs.export, outputs.timeline, outputs.gantt
    check_team_export(export)
    spec = load_shared_cell(cell, rows, cols)
    start = TableState.parse(run.table, spec.grid.rows, spec.grid.cols)
    team = build_team(spec, cache=cache)
    chooser: Chooser
    if authority is Authority.FIXED:
        chooser, played = fixed, "fixed (VIBRA's order per arm)"
    elif policy == Solver.GREEDY:
        chooser, played = greedy, "greedy"
    else:
        from lvibra.learning.team_learn import load_team_policy

        chooser, played = load_team_policy(Path(policy), team), f"the policy in {policy}"
    result = simulate_team(CellScene.of_team(spec, team), start, chooser, humans, seed, run.time_limit)
    if timeline is not None:
        result.timeline.write_json(timeline)
        status(f"wrote {timeline}")
    if gantt is not None:
        result.timeline.write_gantt(gantt, f"{spec.name} {spec.grid.rows}x{spec.grid.cols} [{start}], {played}, "
                                           f"seed {seed}", arms=team.names)
        status(f"wrote {gantt}")
    if export is not None:
        export_team(export, spec, team, result.trajectories(), outputs.tool_path)
    if outputs.html is not None:
        from lvibra.cli.replay import write_html
        from lvibra.viz.replay import replay_of_sim

        write_html(outputs.html, replay_of_sim(result, start))
    if outputs.json:
        echo(dumps_json(result.to_json()))
        return
    rate = spec.humans.rate_per_min if humans is None else humans
    echo(f"simulated [{start}] on {spec.name} {spec.grid.rows}x{spec.grid.cols}, arms {', '.join(team.names)} "
         f"playing {played}, {rate:g} people per minute, seed {seed}")
    width = max(len(n) for n in team.names)
    for k, a in enumerate(result.actions, 1):
        echo(f"{k:3d}. {a['arm']:<{width}} {a['agent']:<9} {a['action']:<13} {a['cell']:<4} "
             f"{a['t0']:8.3f} -> {a['t1']:8.3f} s")
    packed = ", ".join(f"{n} {p}" for n, p in zip(team.names, result.packed, strict=True))
    end = f"makespan {result.total_s:.3f} s" if result.done else f"stopped at {result.total_s:.3f} s"
    echo(f"{'done' if result.done else 'NOT done'} ({result.reason}): {end}; packed {packed}, table [{result.table}]; "
         f"{count(result.human_events, 'person', 'people')} came in, {count(result.preemptions, 'preemption')}")
    apart = result.arm_separation
    if apart.t is not None:
        echo(f"closest the arms came: {apart.distance:.3f} m at {apart.t:.2f} s ({apart.ticks} control ticks measured)")
    moving = [s for s in result.separation if s.distance is not None]
    if moving:
        s = min(moving, key=lambda s: s.margin)
        echo(f"closest a person came to an arm in motion: {s.distance:.3f} m (S_p there {s.protective:.3f} m)")
    speed = result.to_json()
    for arm in team.names:
        if speed["slowed_s"][arm] or speed["stopped_s"][arm]:
            echo(f"{arm}: slowed {speed['slowed_s'][arm]:.3f} s, stopped {speed['stopped_s'][arm]:.3f} s, "
                 f"{count(speed['restarts'][arm], 'restart')} with a person still in the cell")
