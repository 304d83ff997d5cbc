"""`avos bench drqn-cartpole`: DRQN against RecurrentPPO on CartPole-v1 with the velocities hidden."""

from __future__ import annotations

import os

import typer
from rich.table import Table

from avos_cli.console import console, progress


def _run_one_thread(algorithm: str, steps: int, seed: int, eval_every: int, episodes: int, on_eval):
    """One benchmark run with one torch thread (in this process or a worker)."""
    import torch
    from sb3_drqn.benchmark import run

    torch.set_num_threads(1)
    return run(algorithm, steps, seed, eval_every, episodes, on_eval=on_eval)


def drqn_cartpole(
    steps: int = typer.Option(
        100_000, help="Environment steps each algorithm trains for (RL Zoo's RecurrentPPO budget)."
    ),
    seed: list[int] = typer.Option([0], help="Seed (repeat the option for several); both algorithms get each."),
    eval_every: int = typer.Option(5_000, help="Evaluate every this many steps."),
    episodes: int = typer.Option(20, help="Greedy episodes per evaluation."),
    workers: int = typer.Option(1, help="Runs at once, one process and one torch thread each."),
) -> None:
    """Train DRQN and sb3-contrib's RecurrentPPO on the same budget and seeds; print rewards and times."""
    from avos.parallel import progress_channel, run_units
    from sb3_drqn.benchmark import ALGORITHMS

    pairs = [(algorithm, s) for s in seed for algorithm in ALGORITHMS]
    load_before = os.getloadavg()[0]
    with progress() as bar:
        tasks = [bar.add_task(f"{algorithm} seed {s}", total=steps, status="") for algorithm, s in pairs]

        def show(index: int, done: int, mean: float) -> None:
            bar.update(tasks[index], completed=done, status=f"mean reward {mean:.0f}")

        with progress_channel(show, workers) as reporter:
            units = [(a, steps, s, eval_every, episodes, reporter(i)) for i, (a, s) in enumerate(pairs)]
            by_index = dict(run_units(_run_one_thread, units, workers))
    results = [by_index[i] for i in range(len(pairs))]
    title = f"CartPole-v1 without velocities, {steps} steps, greedy means over {episodes} episodes"
    table = Table(title=title)
    columns = ("algorithm", "seed", "steps", "≥450 at step", "final eval", "best eval (step)", "best model", "train s")
    for column in columns:
        table.add_column(column, no_wrap=column == "algorithm")
    for r in results:
        solved = "-" if r.solved_at is None else str(r.solved_at)
        best_eval = max(reward for _, reward in r.curve)
        row = (r.algorithm, str(r.seed), str(r.steps), solved, f"{r.final_reward:.1f}")
        table.add_row(
            *row,
            f"{best_eval:.1f} ({r.best_step})",
            f"{r.best_reward:.1f} ± {r.best_std:.1f}",
            f"{r.train_seconds:.1f}",
        )
    console.print(table)
    console.print(
        f"evaluations every {eval_every} steps; 'best model': the checkpoint of the best evaluation, evaluated "
        f"again on {episodes} new episodes; train s: wall time without evaluations, 1 torch thread, "
        f"{workers} run(s) at once; "
        f"load average {load_before:.1f} at the start, {os.getloadavg()[0]:.1f} at the end"
    )


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``avos bench drqn-cartpole``."""
    bench.command("drqn-cartpole")(drqn_cartpole)
