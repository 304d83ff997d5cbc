"""The learners' benchmarks: `avos bench learn` (how fast a config learns on a store, where the time goes) and
`avos bench drqn-cartpole` (DRQN and PQN against RecurrentPPO on CartPole-v1 with the velocities hidden)."""

from __future__ import annotations

import os
import statistics
from pathlib import Path

import typer
from rich.table import Table

from avos_cli import CONFIGS
from avos_cli.console import console, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def bench_learn_command(
    store: Path = typer.Option(..., "--store", help="Feature store to learn on (its training split)."),
    config: list[Path] = typer.Option(
        [CONFIGS / "pqn.yaml", CONFIGS / "quick.yaml"], "--config", help="Training config (repeat for several)."
    ),
    seconds: float = typer.Option(60.0, help="Length of each timed stretch, after the learner's warm-up."),
    repeats: int = typer.Option(3, min=1, help="Timed stretches per config; the table shows medians."),
    set_: list[str] = typer.Option(None, "--set", help="Override a key of every config, e.g. --set pqn.n_epochs=2."),
    reference: bool = typer.Option(
        False, help="Also time the reference PQN learner (the implementation before it was made fast), interleaved."
    ),
    profile: bool = typer.Option(False, help="Also show where each learner's iteration time goes, per section."),
    flops: bool = typer.Option(
        False,
        help="Also count each learner's FLOPs per env step (in a separate stretch) and the speed they allow at this "
        "machine's float32 matrix-product peak on the config's threads.",
    ),
    flops_steps: int = typer.Option(
        20_000, min=1, help="With --flops: env steps counted (PQN: rounded to whole iterations, at least one)."
    ),
) -> None:
    """How fast each config learns: env steps consumed and gradient samples per second (medians)."""
    from avos.training_bench import learning_flops, learning_speed

    load_before = os.getloadavg()[0]
    learners = [False, True] if reference else [False]
    table = Table(title=f"Learning speed on {store} (medians of {repeats} × {seconds:g} s)")
    for column in ("config", "algorithm", "env steps/s", "CPU s per 1M steps", "gradient samples/s", "updates/s"):
        table.add_column(column)
    profiles, bounds = [], []
    with progress() as bar:
        task = bar.add_task("timing", total=len(config) * repeats * len(learners), status="")
        for path in config:
            runs = {learner: [] for learner in learners}
            for k in range(repeats):
                for learner in learners:  # interleaved, so that a change of load touches both alike
                    bar.update(task, status=f"{path.name} {k + 1}/{repeats}{' reference' if learner else ''}")
                    runs[learner].append(learning_speed(path, store, seconds, set_, k, profile, learner))
                    bar.advance(task)
            for learner in learners:
                timed = runs[learner]
                table.add_row(
                    path.name,
                    timed[0].algorithm,
                    f"{statistics.median(r.env_steps_per_second for r in timed):,.0f}",
                    f"{statistics.median(1e6 * r.cpu_seconds / r.env_steps for r in timed):,.1f}",
                    f"{statistics.median(r.gradient_samples_per_second for r in timed):,.0f}",
                    f"{statistics.median(r.updates / r.seconds for r in timed):,.1f}",
                )
                if profile:
                    profiles.append((path.name, timed))
                if flops:
                    bar.update(task, status=f"{path.name} counting FLOPs{' reference' if learner else ''}")
                    counted = learning_flops(path, store, flops_steps, set_, 0, learner)
                    speed = statistics.median(r.env_steps_per_second for r in timed)
                    bounds.append((path.name, timed[0].algorithm, counted, speed))
    console.print(table)
    for name, timed in profiles:
        console.print(_profile_table(name, timed))
    if bounds:
        console.print(_bound_table(bounds))
    console.print(
        f"one process, the config's torch threads; timed from the first gradient step; load average "
        f"{load_before:.1f} at the start, {os.getloadavg()[0]:.1f} at the end"
    )


def _profile_table(config: str, runs) -> Table:
    """Wall and CPU time per section, per million env steps (medians over the runs), and each section's share."""
    names = list(dict.fromkeys(name for r in runs for name in r.sections.wall))

    def median(kind: str, name: str | None) -> float:
        values = []
        for r in runs:
            times = getattr(r.sections, kind)
            total = r.seconds if kind == "wall" else r.cpu_seconds
            values.append((total - sum(times.values()) if name is None else times.get(name, 0.0)) * 1e6 / r.env_steps)
        return statistics.median(values)

    table = Table(title=f"Where {runs[0].algorithm}'s time goes with {config} (seconds per 1M env steps)")
    for column in ("section", "wall s", "CPU s", "share of wall"):
        table.add_column(column)
    wall_total = statistics.median(1e6 * r.seconds / r.env_steps for r in runs)
    for name in [*names, None]:
        wall = median("wall", name)
        table.add_row(
            name or "rest (callbacks, logging)", f"{wall:.1f}", f"{median('cpu', name):.1f}", f"{wall / wall_total:.0%}"
        )
    table.add_row(
        "total",
        f"{wall_total:.1f}",
        f"{statistics.median(1e6 * r.cpu_seconds / r.env_steps for r in runs):.1f}",
        "100%",
    )
    return table


def _bound_table(bounds: list[tuple[str, str, float, float]]) -> Table:
    """Each learner's FLOPs per env step against this machine's matrix-product peak: the speed the same work
    could reach if every product ran at the peak (the element-wise work and Python not counted)."""
    from sb3_drqn.profiling import matmul_peak

    peak = matmul_peak()  # on the threads the last config set: both PQN configs use 1
    table = Table(title=f"Arithmetic bound: float32 matrix-product peak {peak / 1e9:.1f} GFLOP/s on {_threads()}")
    for column in ("config", "algorithm", "MFLOP per env step", "GFLOP/s reached", "share of peak",
                   "env steps/s at the peak"):  # fmt: skip
        table.add_column(column)
    for name, algorithm, per_step, speed in bounds:
        table.add_row(name, algorithm, f"{per_step / 1e6:.2f}", f"{per_step * speed / 1e9:.1f}",
                      f"{per_step * speed / peak:.0%}", f"{peak / per_step:,.0f}")  # fmt: skip
    return table


def _threads() -> str:
    import torch

    count = torch.get_num_threads()
    return f"{count} thread{'s' * (count != 1)}"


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
    """Add ``avos bench learn`` and ``avos bench drqn-cartpole``."""
    bench.command("learn")(bench_learn_command)
    bench.command("drqn-cartpole")(drqn_cartpole)
