"""`avos bench drqn-cartpole`: DRQN and PQN against RecurrentPPO on CartPole-v1 with the velocities hidden."""

from __future__ import annotations

import os

import typer
from rich.table import Table

from avos_cli.console import console, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def _run_one_thread(algorithm: str, steps, seed: int, eval_every, episodes: int, seconds, on_eval):
    """One benchmark run with one torch thread (in this process or a worker)."""
    import torch
    from sb3_drqn.benchmark import run

    torch.set_num_threads(1)
    return run(algorithm, steps, seed, eval_every, episodes, on_eval=on_eval, seconds=seconds)


def drqn_cartpole(
    steps: int = typer.Option(
        None, help="Environment steps each algorithm trains for (default: 100k for DRQN and RecurrentPPO, 400k PQN)."
    ),
    seed: list[int] = typer.Option([0], help="Seed (repeat the option for several); every algorithm gets each."),
    eval_every: int = typer.Option(None, help="Evaluate every this many steps (default: 5k; PQN 20k)."),
    episodes: int = typer.Option(20, help="Greedy episodes per evaluation."),
    seconds: float = typer.Option(None, help="Wall-clock budget of each run's training (evaluations excluded)."),
    algorithm: list[str] = typer.Option(None, help="Algorithms to run, repeated (default: drqn, pqn, recurrent_ppo)."),
    workers: int = typer.Option(1, help="Runs at once, one process and one torch thread each."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
) -> None:
    """Train DRQN, PQN and sb3-contrib's RecurrentPPO on the same seeds (and wall-clock budget); print rewards and
    times."""
    from avos.parallel import progress_channel, run_units
    from sb3_drqn.benchmark import ALGORITHMS, BUDGETS, EVAL_PERIODS

    unknown = sorted(set(algorithm or []) - set(ALGORITHMS))
    if unknown:
        raise typer.BadParameter(f"unknown algorithm {unknown}; use some of {list(ALGORITHMS)}.")
    pairs = [(a, s) for s in seed for a in ALGORITHMS if not algorithm or a in algorithm]
    load_before = os.getloadavg()[0]
    with progress() as bar:
        tasks = [bar.add_task(f"{a} seed {s}", total=steps or BUDGETS[a], status="") for a, s in pairs]

        def show(index: int, done: int, mean: float) -> None:
            bar.update(tasks[index], completed=done, status=f"mean reward {mean:.0f}")

        with progress_channel(show, workers, executor, ray_address) as reporter:
            units = [(a, steps, s, eval_every, episodes, seconds, reporter(i)) for i, (a, s) in enumerate(pairs)]
            by_index = dict(run_units(_run_one_thread, units, workers, executor, ray_address))
    results = [by_index[i] for i in range(len(pairs))]
    budget = "" if seconds is None else f", {seconds:g} s of training each"
    table = Table(title=f"CartPole-v1 without velocities{budget}, greedy means over {episodes} episodes")
    columns = ("algorithm", "seed", "steps", "≥450 at step", "≥450 at s", "final eval", "best eval (step)")
    for column in (*columns, "best model", "train s"):
        table.add_column(column, no_wrap=column == "algorithm")
    for r in results:
        solved = ("-", "-") if r.solved_at is None else (str(r.solved_at), f"{r.solved_seconds:.0f}")
        best_eval = max(reward for _, reward in r.curve)
        table.add_row(
            r.algorithm,
            str(r.seed),
            str(r.steps),
            *solved,
            f"{r.final_reward:.1f}",
            f"{best_eval:.1f} ({r.best_step})",
            f"{r.best_reward:.1f} ± {r.best_std:.1f}",
            f"{r.train_seconds:.1f}",
        )
    console.print(table)
    periods = ", ".join(f"{a} {eval_every or EVAL_PERIODS[a]}" for a in ALGORITHMS)
    at_once = f"{workers} run(s)" if executor == "local" else "as many runs as Ray has free CPUs"
    console.print(
        f"evaluations every N steps ({periods}); 'best model': the checkpoint of the best evaluation, evaluated "
        f"again on {episodes} new episodes; train s and ≥450 at s: wall time without evaluations, 1 torch thread, "
        f"{at_once} at once; "
        f"load average {load_before:.1f} at the start, {os.getloadavg()[0]:.1f} at the end"
    )


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``avos bench drqn-cartpole``."""
    bench.command("drqn-cartpole")(drqn_cartpole)
