"""`avos bench executor`: the per-unit cost of Ray against the local pool, and an evaluation's wall time on each."""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import typer

from avos_cli.console import console, number_table
from avos_cli.executor import RAY_ADDRESS


def bench_executor(
    units: int = typer.Option(200, min=2, help="Empty units per repeat."),
    workers: int = typer.Option(2, min=2, help="Local worker processes (a local Ray gets every core)."),
    repeats: int = typer.Option(3, min=1, help="Timed repeats; the table shows medians."),
    store: Path = typer.Option(None, "--store", help="Also time `avos eval` on this feature store (with --tasks)."),
    tasks: Path = typer.Option(None, "--tasks", help="Task list for the timed evaluation."),
    methods: str = typer.Option("random,random-threshold", help="Comma-separated methods of the timed evaluation."),
    ray_address: str = RAY_ADDRESS,
) -> None:
    """Per-unit overhead of `--executor ray` against the local pool (empty units), and with --store and --tasks
    the wall time of the same evaluation on each."""
    from avos.env.bench import machine
    from avos.evaluation import read_tasks
    from avos.evaluation.search import evaluate_search
    from avos.parallel_bench import unit_overhead
    from avos.parallel_ray import import_ray

    if (store is None) != (tasks is None):
        raise typer.BadParameter("give both --store and --tasks, or neither.", param_hint="--store/--tasks")
    ray = import_ray()
    load_before = os.getloadavg()[0]
    names = [m.strip() for m in methods.split(",") if m.strip()]
    eval_columns = ("eval wall s",) if store else ()
    table = number_table(
        f"{units} empty units × {repeats} (medians); local: {workers} workers",
        ("executor", "start s", "first unit s", "per further unit ms", *eval_columns),
    )
    for executor in ("local", "ray"):
        cost = unit_overhead(executor, units, workers, repeats, ray_address)
        cells = [executor, f"{cost.start_seconds:.2f}", f"{cost.first_unit_seconds:.3f}", f"{cost.per_unit_ms:.2f}"]
        if store:
            times = []
            for _ in range(repeats):
                with tempfile.TemporaryDirectory(prefix="avos-bench-executor-") as out:
                    start = time.perf_counter()
                    evaluate_search(store, read_tasks(tasks), names, Path(out), workers=workers, executor=executor,
                                    ray_address=ray_address)  # fmt: skip
                    times.append(time.perf_counter() - start)
            cells.append(f"{statistics.median(times):.2f}")
        table.add_row(*cells)
    console.print(table)
    cpus = ray.cluster_resources().get("CPU", 0)
    timed = f"eval wall s: `avos eval` of {', '.join(names)} on {tasks} ({store}) in this process; " if store else ""
    console.print(
        f"machine: {machine()}; Ray {ray.__version__} with {cpus:g} CPUs; start s: Ray's start, once per command "
        f"(the local pool starts inside its first unit); {timed}load average {load_before:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end",
        soft_wrap=True,
    )


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add ``avos bench executor``."""
    bench.command("executor")(bench_executor)
