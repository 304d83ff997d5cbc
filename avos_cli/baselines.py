"""`avos train-aic` and `avos bench bayesian`."""

from __future__ import annotations

import tempfile
from pathlib import Path

import typer
from rich.table import Table

from avos_cli.console import console, progress


def train_aic_command(
    store: Path = typer.Option(..., help="Feature store (one proposal type) from `avos cache-features`."),
    out: Path = typer.Option(..., help="AIC weights file to write (.npz)."),
    split: str = typer.Option("train", help="The store split whose scans it trains on."),
    horizon: int = typer.Option(10, min=1, help="Fitted Q iterations: the actions ahead it plans for."),
    discount: float = typer.Option(0.9, min=0.0, max=1.0, help="Discount of later confidence rises."),
) -> None:
    """Train AIC, the approach-only policy (reward: the rise of the target's confidence), on a store's split."""
    from avos.baselines.aic import save_aic, train_aic
    from avos.env.search_env import split_scans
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


def bench_bayesian_command(
    world: Path = typer.Option(..., help="AVD-format world (e.g. `avos make-world --preset small`)."),
    store: Path = typer.Option(
        None, help="Feature store of the world [default: a perfect-classifier GT store written to a temp folder]."
    ),
    scan: str = typer.Option(None, help="Scan to plan in [default: the world's first test-arrangement scan]."),
    episodes: int = typer.Option(3, min=1, help="Search episodes (random start and present target)."),
    seed: int = typer.Option(0, help="Fixes the episodes and the planner's tie breaks."),
    config: Path = typer.Option(None, help="Baselines config YAML [default: the built-in defaults]."),
    set_: list[str] = typer.Option(None, "--set", help="Config override key=value, e.g. bayesian.voxel_size=0.2."),
) -> None:
    """Median time of one Bayesian planning step (integrate the view, update, ray-cast the next poses)."""
    from avos.baselines.base import BaselinesConfig
    from avos.baselines.bench import bench_bayesian, write_oracle_store
    from avos.config import load_config
    from avos.dataset import open_world
    from avos.env.bench import machine

    settings = load_config(BaselinesConfig, config, set_)
    opened = open_world(world)
    scan = scan or (opened.split("test_arrangement") or list(opened.scan_names))[0]
    console.print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        if store is None:
            with console.status("writing a perfect-classifier GT store"):
                # the training scans too: the planner calibrates its sensor model on them
                scans = list(dict.fromkeys([*opened.split("train"), scan]))
                store = write_oracle_store(opened, Path(tmp) / "store", scans)
        with console.status(f"planning {episodes} episodes in {scan}"):
            times = bench_bayesian(opened, store, scan, episodes, seed, settings)
    table = Table("scan", "images", "voxels", "steps", "median ms", "CPU ms", "p90 ms", title="one planning step")
    p90 = 1000 * sorted(times.wall)[int(0.9 * (len(times.wall) - 1))]
    table.add_row(
        scan, str(len(opened.scan(scan))), f"{times.voxels:,}", str(len(times.wall)),
        f"{times.median_ms:.1f}", f"{times.cpu_median_ms:.1f}", f"{p90:.1f}",
    )  # fmt: skip
    console.print(table)
    console.print(f"voxel size {settings.bayesian.voxel_size} m; CPU ms: the median CPU time of this process per step")
    console.print(f"{times.declared_correctly} of {times.episodes} episodes ended in a correct declaration")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("train-aic")(train_aic_command)
    bench.command("bayesian")(bench_bayesian_command)
