"""`avos bench drqn-cartpole`: DRQN against RecurrentPPO on CartPole-v1 with the velocities hidden."""

from __future__ import annotations

import typer
from rich.table import Table

from avos_cli.console import console, progress


def drqn_cartpole(
    steps: int = typer.Option(60_000, help="Environment steps each algorithm trains for."),
    seed: list[int] = typer.Option([0], help="Seed (repeat the option for several); both algorithms get each."),
    eval_every: int = typer.Option(10_000, help="Evaluate every this many steps."),
    episodes: int = typer.Option(20, help="Greedy episodes per evaluation."),
) -> None:
    """Train DRQN and sb3-contrib's RecurrentPPO on the same budget and seeds; print rewards and times."""
    import torch
    from sb3_drqn.benchmark import ALGORITHMS, run

    torch.set_num_threads(1)
    results = []
    with progress() as bar:
        for s in seed:
            for algorithm in ALGORITHMS:
                task = bar.add_task(f"{algorithm} seed {s}", total=steps, status="")

                def show(done: int, mean: float, task=task) -> None:
                    bar.update(task, completed=done, status=f"mean reward {mean:.0f}")

                results.append(run(algorithm, steps, s, eval_every, episodes, on_eval=show))
    table = Table(title=f"CartPole-v1 without velocities, {steps} steps, mean over {episodes} episodes")
    for column in ("algorithm", "seed", "steps", "mean reward", "best eval (step)", "≥450 at step", "train s"):
        table.add_column(column, no_wrap=column == "algorithm")
    for r in results:
        solved = "-" if r.solved_at is None else str(r.solved_at)
        reward = f"{r.mean_reward:.1f} ± {r.std_reward:.1f}"
        best_step, best = max(r.curve, key=lambda point: point[1])
        row = (r.algorithm, str(r.seed), str(r.steps), reward, f"{best:.1f} ({best_step})", solved)
        table.add_row(*row, f"{r.train_seconds:.1f}")
    console.print(table)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``avos bench drqn-cartpole``."""
    bench.command("drqn-cartpole")(drqn_cartpole)
