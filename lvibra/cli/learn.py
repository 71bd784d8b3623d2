"""``lvibra paper table1`` and ``lvibra train``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lvibra.cli.app import (
    CacheOption,
    CellOption,
    ColsOption,
    RowsOption,
    app,
    cell_file,
    check_output,
    echo,
    paper_app,
    status,
)
from lvibra.errors import LvibraError
from lvibra.io import check_distinct, dumps_json
from lvibra.learning.modes import Architecture, Reward, ShapingName
from lvibra.learning.paper import TABLE1_EPISODES
from lvibra.learning.tabular.config import ENVS, EPISODES_PER_STATE, LARGE_ENVS, LARGE_STATES, MIN_EPISODES
from lvibra.learning.team_learner import DEFAULT_EPISODES, LearnerKind


@paper_app.command("table1")
def paper_table1(
    json_output: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    episodes: Annotated[int, typer.Option("--episodes", help="Training episodes.")] = TABLE1_EPISODES,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run.")] = 0,
    shaping: Annotated[
        ShapingName, typer.Option("--shaping", help="table1 (what Table 1 was produced with) or text (the prose).")
    ] = ShapingName.TABLE1,
) -> None:
    """Train per section 6 and print Table 1: learned, exact and the paper's Q-values."""
    from lvibra.learning.paper import PAPER_BEST, reproduce_table1

    result = reproduce_table1(episodes=episodes, seed=seed, shaping=shaping)
    if json_output:
        echo(dumps_json(result.to_dict()))
        return
    echo(f"Table 1, two-cell grid, {shaping} shaping, gamma = {result.gamma:g} (inferred from the table)")
    if result.greedy_optimal:
        claim = "under" if result.iterations < 20000 else "NOT under"
        converged = (f"the greedy policy is optimal in every state from iteration {result.iterations} "
                     f"(episode {result.episodes_to_converge}) on: {claim} the paper's 20000")
    else:
        converged = "the final greedy policy is NOT optimal in every state"
    echo(f"{episodes} episodes, {result.updates} Q-updates; {converged}")
    for name, actions in result.states.items():
        echo(f"\nstate [{name}], arm over the first cell   learned    exact    paper")
        for action, v in actions.items():
            mark = " <- paper's best" if action == PAPER_BEST[name] else ""
            echo(f"  {action:<34} {v['learned']:8.3f} {v['exact']:8.3f} {v['paper']:8.2f}{mark}")


@app.command("train")
def train_command(
    output: Annotated[Path, typer.Option("-o", "--output", help="Policy file (.npz) to write.")],
    cell: CellOption = "panda",
    rows: RowsOption = None,
    cols: ColsOption = None,
    reward: Annotated[Reward, typer.Option("--reward", help="time (task time from the motion model) or paper (+-1 shaping).")] = Reward.TIME,
    episodes: Annotated[int | None, typer.Option("--episodes", help=f"Training episodes (default: {EPISODES_PER_STATE} per state, at least {MIN_EPISODES}; cells of several arms: {DEFAULT_EPISODES}).")] = None,
    envs: Annotated[int | None, typer.Option("--envs", help=f"Parallel episodes sharing the Q-table (1: the plain reference loop; default {ENVS}, {LARGE_ENVS} above {LARGE_STATES} states).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of start tables and exploration.")] = 0,
    alpha: Annotated[float | None, typer.Option("--alpha", help="Learning rate; 0 is the paper's 1/(1 + visits).")] = None,
    gamma: Annotated[float | None, typer.Option("--gamma", help="Discount factor (time: 1.0, paper: 0.9).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the interrupted run from its checkpoint.")] = False,
    curve: Annotated[Path | None, typer.Option("--curve", help="Write the learning curve to this PNG.")] = None,
    learner: Annotated[LearnerKind | None, typer.Option("--learner", help="Cells of several arms: independent (a Q-table per arm over its own observation) or central (one over the joint state; the default). neural (the compact learner, a network over the cells: on one-arm cells any grid size, see --sizes; on two-arm cells one network for both arms, see --steps).")] = None,
    sizes: Annotated[str | None, typer.Option("--sizes", help="--learner neural: the grid sizes to learn on together, e.g. 2x2,3x3,4x4 (default: the cell's grid).")] = None,
    steps: Annotated[int | None, typer.Option("--steps", help="--learner neural: environment steps (two arms: decisions) of the run (default 1,000,000).")] = None,
    updates: Annotated[int | None, typer.Option("--updates", help="--learner neural: gradient updates per step of every episode (default 4; 8 learns 4x4 to 6x6 closer to the optimum in about twice the time).")] = None,
    net: Annotated[Architecture | None, typer.Option("--net", help="--learner neural: cells (shared across cells, any grid; the default) or mlp (the paper's MLP over the state, one grid).")] = None,
    cache: CacheOption = True,
) -> None:
    """Learn with Q-learning in which order the agents should act; write the policy file (on a
    cell of several arms: SMDP Q-learning in the arms' Markov game, see --learner)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

    from lvibra.cell.spec import load_cell
    from lvibra.learning.tabular.checkpoint import checkpoint_path, lock_path, output_lock
    from lvibra.learning.tabular.figure import plot_curve
    from lvibra.learning.tabular.progress import TrainingProgress
    from lvibra.learning.tabular.train import check_trainable, target_for, train_policy
    from lvibra.motion.build import build_motion_model

    check_output(output, "-o")
    check_output(curve, "--curve", (".png",))
    check_output(checkpoint_path(output), "the checkpoint of -o")
    check_distinct({"-o": output, "--curve": curve, "the checkpoint of -o": checkpoint_path(output),
                    "the lock of -o": lock_path(output)}, {"--cell": cell_file(cell)})
    given = {"--reward": reward is not Reward.TIME, "--episodes": episodes is not None, "--envs": envs is not None,
             "--alpha": alpha is not None, "--gamma": gamma is not None, "--resume": resume, "--curve": curve is not None,
             "--rows": rows is not None, "--cols": cols is not None, "--sizes": sizes is not None,
             "--steps": steps is not None, "--net": net is not None, "--updates": updates is not None}
    if _train_elsewhere(output, cell, rows, cols, learner, episodes, (steps, updates), sizes, net, seed, resume, curve,
                        cache, {flag for flag, on in given.items() if on}):
        return
    if learner is not None:
        raise LvibraError(f"--learner is for cells of several arms; cell {cell} has one arm: leave --learner out")
    spec = load_cell(cell, rows, cols)
    check_trainable(spec, reward)  # before the motion model is built
    with output_lock(output):  # a second run on -o stops here, before any work
        model = build_motion_model(spec, cache=cache)
        target = target_for(spec, model, reward)
        config = target.config(episodes=episodes, envs=envs, seed=seed, alpha=alpha, gamma=gamma)
        bar = Progress(
            TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
            TextColumn("eps {task.fields[eps]:.4f}"), TextColumn("mean {task.fields[mean]}"),
            TimeElapsedColumn(), transient=False, console=Console(stderr=True),
        )
        task: list[TaskID] = []

        def progress(snapshot: TrainingProgress) -> None:
            if not task:  # the run has started (a checkpoint to resume was found, if asked for)
                status(f"training {config.episodes:,} episodes ({config.envs} in parallel) on {target.mdp.n_states:,} "
                        f"states x {target.mdp.n_actions} actions; checkpoints go to {checkpoint_path(output)}")
                bar.start()
                task.append(bar.add_task("train", total=config.episodes, eps=config.epsilon, mean="-"))
            bar.update(task[0], completed=snapshot.finished, eps=snapshot.epsilon,
                       mean=f"{snapshot.measure} {snapshot.mean_text()}")

        try:
            policy, state = train_policy(target, config, output, resume=resume, progress=progress)
        finally:
            bar.stop()
    summary = TrainingProgress.of(state, config, target.identity.reward)
    status(f"wrote {output}")
    echo(f"{output}: {policy.meta.n_states:,} states x {policy.meta.n_actions} actions, "
          f"{state.updates:,} Q-updates; last {summary.recent} episodes: {summary.recent_done:.1%} finished, "
          f"mean {summary.measure} {summary.mean_text()}")
    if curve is not None:
        plot_curve(curve, state, config, target)
        status(f"wrote {curve}")


def _train_elsewhere(output: Path, cell: str, rows: int | None, cols: int | None, learner: LearnerKind | None,
                     episodes: int | None, run: tuple[int | None, int | None], sizes: str | None,
                     net: Architecture | None, seed: int, resume: bool, curve: Path | None, cache: bool,
                     given: set[str]) -> bool:
    """Train with the neural learner or on a cell of several arms when that is what was asked for (True),
    refusing the options that training does not take; False for single-arm tabular training.
    ``run``: the neural learner's --steps and --updates."""
    steps, updates = run
    from lvibra.cell.shared import is_shared_cell

    def refused(takes: set[str]) -> list[str]:
        order = ["--reward", "--episodes", "--envs", "--alpha", "--gamma", "--resume", "--curve", "--rows", "--cols",
                 "--sizes", "--steps", "--net", "--updates"]
        return [flag for flag in order if flag in given and flag not in takes]

    shared = is_shared_cell(cell)
    if learner is LearnerKind.NEURAL and shared:
        from lvibra.cli.team import train_team_command

        train_team_command(output, cell, rows, cols, learner, steps, seed, cache,
                           refused({"--rows", "--cols", "--steps", "--resume"}), resume)
        return True
    if learner is LearnerKind.NEURAL:
        from lvibra.cli.neural import train_neural_command

        train_neural_command(output, cell, sizes, (steps, updates), net, seed, resume, curve, cache,
                             refused({"--sizes", "--steps", "--updates", "--net", "--resume", "--curve"}))
        return True
    neural_only = [flag for flag in ("--sizes", "--steps", "--net", "--updates") if flag in given]
    if neural_only:
        raise LvibraError(f"{neural_only[0]} is for --learner neural; leave it out or add --learner neural")
    if shared:
        from lvibra.cli.team import train_team_command

        train_team_command(output, cell, rows, cols, learner, episodes, seed, cache,
                           refused({"--rows", "--cols", "--episodes"}))
        return True
    return False
