"""`avos bench eval`: episodes, environment steps, wall seconds and steps/s of each method over a task list."""

from __future__ import annotations

from pathlib import Path

import typer

from avos_cli.console import console, number_table
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def bench_eval(
    store: Path = typer.Option(..., "--store", help="Feature store (`avos cache-features` output)."),
    tasks: Path = typer.Option(..., "--tasks", help="Task list (`avos make-tasks --kind search`)."),
    methods: str = typer.Option(
        "random,random-threshold,bayesian", help="Comma-separated methods: ours:RUN, random, bayesian, ..."
    ),
    workers: int = typer.Option(1, min=1, help="Worker processes (as `avos eval --workers`)."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    repeats_random: int = typer.Option(10, min=1, help="Runs of each task for random methods."),
    seed: int = typer.Option(0, help="Fixes every episode's randomness."),
    budget: int = typer.Option(125, min=1, help="Actions per episode."),
    baselines_config: Path = typer.Option(None, help="YAML of the baselines' settings (threshold, aic_weights, ...)."),
    set_: list[str] = typer.Option(None, "--set", help="Override a baselines setting, e.g. --set threshold=0.5."),
    one_by_one: bool = typer.Option(
        False, "--one-by-one", help="Play the trained agent one episode at a time (as before batching), to compare."
    ),
    kind: str = typer.Option(
        "search", help="The protocol timed: search, exploration, approaching or termination (approach tasks)."
    ),
) -> None:
    """Where evaluation time goes: each method's episodes over the task list, timed one method at a time."""
    from avos.baselines import BaselinesConfig
    from avos.config import load_config
    from avos.env.bench import machine
    from avos.evaluation import read_tasks
    from avos.evaluation.bench import MethodProfile, profile_eval
    from avos.evaluation.methods import MethodFactory

    names = [m.strip() for m in methods.split(",") if m.strip()]
    if not names:
        raise typer.BadParameter(
            f"{methods!r}: give at least one method, e.g. random,bayesian.", param_hint="--methods"
        )
    task_list = read_tasks(tasks)
    console.print(f"machine: {machine()}")
    pool = f"{workers} worker(s)" if executor == "local" else "Ray tasks"
    console.print(f"{len(task_list)} tasks of {tasks}, {pool}, random methods ×{repeats_random}")
    columns = ("method", "episodes", "env steps", "wall s", "steps/s") + (("CPU s",) if workers == 1 else ())
    table = number_table(f"{kind} evaluation, per method", columns)
    with console.status("running") as status:
        profiles = profile_eval(
            store, task_list, names, seed=seed, repeats_random=repeats_random, budget=budget, workers=workers,
            factory=MethodFactory(load_config(BaselinesConfig, baselines_config, set_)), where=str(tasks),
            on_method=lambda p: status.update(f"{p.method}: {p.seconds:.1f} s; running the next"),
            batched=not one_by_one, executor=executor, ray_address=ray_address, kind=kind,
        )  # fmt: skip
    total = MethodProfile(
        "all",
        sum(p.episodes for p in profiles),
        sum(p.steps for p in profiles),
        sum(p.seconds for p in profiles),
        sum(p.cpu_seconds for p in profiles),
    )
    for p in [*profiles, total]:
        cpu = (f"{p.cpu_seconds:.1f}",) if workers == 1 else ()
        table.add_row(
            p.method, f"{p.episodes:,}", f"{p.steps:,}", f"{p.seconds:.1f}", f"{p.steps_per_second:,.0f}", *cpu
        )
    console.print(table)
    note = "wall s: each method's run through the evaluation runner, building its policy included"
    if workers == 1:
        note += "; CPU s: this process's CPU time in it (on a shared machine, what the run itself cost)"
    console.print(note)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    bench.command("eval")(bench_eval)
