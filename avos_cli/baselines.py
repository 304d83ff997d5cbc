"""`avos train-aic`, `avos tune-threshold` and `avos bench bayesian`."""

from __future__ import annotations

import tempfile
from pathlib import Path

import typer
from rich.table import Table

from avos_cli.console import console, number_table, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def train_aic_command(
    store: Path = typer.Option(..., help="Feature store (one proposal type) from `avos cache-features`."),
    out: Path = typer.Option(..., help="AIC weights file to write (.npz)."),
    split: str = typer.Option("train", help="The store split whose scans it trains on."),
    horizon: int = typer.Option(10, min=1, help="Fitted Q iterations: the actions ahead it plans for."),
    discount: float = typer.Option(0.9, min=0.0, max=1.0, help="Discount of later confidence rises."),
) -> None:
    """Train AIC, the approach-only policy (reward: the rise of the target's confidence), on a store's split."""
    from avos.baselines.aic import save_aic, train_aic
    from avos.env.tables import split_scans
    from avos.store import open_store

    console.print(f"AIC weights: [bold]{out}[/]")
    opened = open_store(store)
    scans = split_scans(opened.info, split, opened.path)
    with progress() as bar:
        task = bar.add_task("scans", total=len(scans), status="")
        trained = train_aic(opened, scans, horizon, discount, on_scan=lambda s: bar.update(task, advance=1, status=s))
    save_aic(out, trained)
    console.print(
        f"{trained['transitions']:,} transitions of {len(scans)} scans ({trained['proposals']} proposals); "
        f"mean value of in-view starts: {trained['value_first']:.3f} after 1 step, "
        f"{trained['value_last']:.3f} over {horizon}"
    )


def _thresholds(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise typer.BadParameter(f"{text!r}: give comma-separated numbers, e.g. 0.1,0.2,0.3.") from None


def tune_threshold_command(
    store: Path = typer.Option(..., help="Feature store (`avos cache-features`); only its validation scans run."),
    method: str = typer.Option(
        "random-threshold",
        help="random-threshold (search protocol) | certainty-threshold (termination protocol) | bayesian (the "
        "planner's declaration mass, in --protocol) | ours:RUN (the agent's declare margin, in --protocol).",
    ),
    protocol: str = typer.Option(
        None, help="search | termination: where the planner's mass or the agent's margin is tuned."
    ),
    thresholds: str = typer.Option(
        None,
        help="Candidates, comma-separated (default: 0.1,...,0.9 for a threshold; 0.2,0.3,0.4,0.5,0.6,0.8 for the "
        "planner's declaration mass; -20,-10,-5,-2.5,0,2.5,5,10,20 for the agent's declare margin, in reward units).",
    ),
    out: Path = typer.Option(..., help="Output folder: baselines.yaml (the chosen value), tuning.json, tuning.png."),
    tasks: int = typer.Option(1000, min=1, help="Validation tasks (held-out validation scans, else training scans)."),
    seed: int = typer.Option(0, help="Seed of the validation tasks (as train.seed) and of the episodes."),
    repeats_random: int = typer.Option(10, min=1, help="Runs of each task for random methods."),
    workers: int = typer.Option(2, min=1, help="Worker processes."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    baselines_config: Path = typer.Option(
        None, help="YAML of the methods' other settings (default: built-in), e.g. another tuning's baselines.yaml."
    ),
    set_: list[str] = typer.Option(None, "--set", help="Override a baselines setting, e.g. --set rotating_turns=5."),
) -> None:
    """Choose a threshold baseline's threshold, the Bayesian planner's declaration mass or the agent's declare
    margin on validation tasks of the held-out validation scans (the training scans where the store has none; never
    the test scans); pass OUT/baselines.yaml to `avos eval --baselines-config`."""
    from avos.baselines import BaselinesConfig
    from avos.config import load_config
    from avos.dataset.splits import validation_of
    from avos.evaluation.tuning import grid_edge, tune_threshold, tuned_setting, tuning_candidates
    from avos.store import open_store

    setting, protocol = tuned_setting(method, protocol)
    candidates = tuning_candidates(setting, None if thresholds is None else _thresholds(thresholds))
    label = setting.rpartition(".")[2].replace("_", " ")  # bayesian.declare_mass: "declare mass"
    validation = validation_of(open_store(store).splits)
    console.print(f"Tuning {method}'s {label} ({protocol} protocol) on {tasks} validation tasks into [bold]{out}[/]")
    console.print(f"  {validation.note}")
    scans = "held-out scans" if validation.held_out else "training scans"
    table = number_table(f"{method}, validation ({scans})", (label, "episodes", "success", "95% CI"))

    def show(value, rate) -> None:
        lo, hi = rate.success_rate_ci
        table.add_row(f"{value:g}", f"{rate.episodes:,}", f"{rate.success_rate:.3f}", f"{lo:.3f}–{hi:.3f}")
        console.print(f"  {label} {value:g}: success {rate.success_rate:.3f}")

    choice = tune_threshold(
        store, method, candidates, out, load_config(BaselinesConfig, baselines_config, set_), tasks, seed,
        repeats_random, workers, executor, ray_address, on_candidate=show, protocol=protocol,
    )  # fmt: skip
    console.print(table)
    console.print(f"Chosen: {label} {choice.chosen:g}; settings in [bold]{out / 'baselines.yaml'}[/]")
    edge = grid_edge(candidates, choice.chosen)
    if edge:
        console.print(
            f"[yellow]Note:[/] {choice.chosen:g} is the {edge} candidate: the best {label} may lie beyond it; "
            "give --thresholds with values past it to see."
        )


def bench_bayesian_command(
    world: Path = typer.Option(..., help="AVD-format world (e.g. `avos make-world --preset small`)."),
    store: Path = typer.Option(
        None, help="Feature store of the world (default: a perfect-classifier GT store written to a temp folder)."
    ),
    scan: str = typer.Option(None, help="Scan to plan in (default: the world's first test-arrangement scan)."),
    episodes: int = typer.Option(3, min=1, help="Search episodes (random start and present target) in --scan."),
    tasks: Path = typer.Option(None, help="Task list to plan instead of --scan's random episodes (its scans)."),
    seed: int = typer.Option(0, help="Fixes the episodes and the planner's tie breaks."),
    config: Path = typer.Option(None, help="Baselines config YAML (default: the built-in defaults)."),
    set_: list[str] = typer.Option(None, "--set", help="Config override key=value, e.g. bayesian.voxel_size=0.2."),
) -> None:
    """Time of one Bayesian planning step (integrate the view, update, ray-cast the next poses), the planner
    beside its former whole-grid implementation on the same steps, and how often the two act alike."""
    from avos.baselines.base import BaselinesConfig
    from avos.baselines.bench import compare_planners, random_tasks, write_oracle_store
    from avos.config import load_config
    from avos.dataset import open_world
    from avos.env.bench import machine
    from avos.env.tasks import task_scans
    from avos.evaluation import read_tasks

    settings = load_config(BaselinesConfig, config, set_)
    opened = open_world(world)
    scan = scan or (opened.split("test_arrangement") or list(opened.scan_names))[0]
    task_list = read_tasks(tasks) if tasks is not None else None
    scans = task_scans(task_list) if task_list is not None else [scan]
    console.print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        if store is None:
            with console.status("writing a perfect-classifier GT store"):
                # the training scans too: the planner calibrates its sensor model on them
                store = write_oracle_store(
                    opened, Path(tmp) / "store", list(dict.fromkeys([*opened.split("train"), *scans]))
                )
        task_list = task_list or random_tasks(opened, store, scan, episodes, seed)
        with console.status(f"planning {len(task_list)} episodes in {', '.join(scans)} with both planners"):
            result = compare_planners(opened, store, task_list, settings, seed)
    images = ", ".join(str(len(opened.scan(s))) for s in scans)
    grid = f"{result.voxels:,} voxels of {settings.bayesian.voxel_size} m" + (" in the last" if len(scans) > 1 else "")
    console.print(f"{', '.join(scans)}: {images} images; {grid}")
    table = Table("planner", "steps", "median ms", "CPU ms", "p90 ms", "once s", title="one planning step")
    for name, times in (("reference (whole grid)", result.reference), ("new (footprints)", result.new)):
        table.add_row(name, str(len(times.wall)), f"{times.median_ms:.2f}", f"{times.cpu_median_ms:.2f}",
                      f"{times.p90_ms:.2f}", f"{times.prepare:.1f}")  # fmt: skip
    console.print(table)
    cpu = result.reference.cpu_median_ms / max(result.new.cpu_median_ms, 1e-9)
    console.print(f"speed-up of the median step: {result.speedup:.1f}× wall-clock, {cpu:.1f}× CPU")
    console.print(
        f"same action in {result.agreeing:,} of {result.steps:,} steps ({100 * result.agreement:.2f}%); "
        f"{result.declared_correctly} of {result.episodes} episodes ended in a correct declaration"
    )
    console.print("CPU ms: the median CPU time of this process per step; once s: the episode starts and the new "
                  "planner's footprints of every pose of the scan, computed before its first step there")  # fmt: skip


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("train-aic")(train_aic_command)
    app.command("tune-threshold")(tune_threshold_command)
    bench.command("bayesian")(bench_bayesian_command)
