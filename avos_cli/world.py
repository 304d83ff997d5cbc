"""`avos make-world`, `avos world-stats` and `avos bench world`."""

from __future__ import annotations

import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import typer
from avos.dataset import open_world
from avos.dataset.world_stats import write_world_stats
from avos.synthetic.world import PRESETS, make_world, resolve_preset, world_specs

from avos_cli.console import console, number_table, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def make_world_command(
    out: Path = typer.Option(..., "--out", help="World folder to write (scans already there are kept)."),
    preset: str = typer.Option("small", help=f"World size: {' | '.join(PRESETS)}."),
    seed: int = typer.Option(0, help="Fixes the whole world; the same seed gives byte-identical files."),
    workers: int = typer.Option(2, help="Worker processes (one scan each)."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    width: int = typer.Option(None, help="Image width (default: the preset's; keep 16:9 with --height)."),
    height: int = typer.Option(None, help="Image height (default: the preset's)."),
    train_arrangements: int = typer.Option(
        None, help="Arrangements trained on per training home, 1-7 (default: the preset's; paper-x4: 2)."
    ),
    extra_train_homes: int = typer.Option(
        None, help="Further training homes of each difficulty (default: the preset's; paper-x4: 4)."
    ),
) -> None:
    """Write a synthetic AVD-format world: scans, product images, splits (train, validation, test)."""
    console.print(f"Writing a [bold]{preset}[/] world to [bold]{out}[/]")
    options = dict(train_arrangements=train_arrangements, extra_train_homes=extra_train_homes)
    n_scans = sum(len(g) for g in world_specs(resolve_preset(preset, **options), seed).values())
    with progress() as bar:
        task = bar.add_task("scans", total=n_scans, status="")

        def done(summary: dict) -> None:
            note = "kept" if summary.get("skipped") else f"{summary['images']} images"
            bar.update(task, advance=1, status=f"{summary['scan']}: {note}")

        splits = make_world(out, preset, seed, workers, width, height, done, executor, ray_address, **options)
    for split, scans in splits.items():
        console.print(f"  {split}: {', '.join(f'{s} ({d})' for s, d in scans.items())}")


def world_stats_command(
    world: Path = typer.Argument(..., help="An AVD-format world (real AVD or `avos make-world` output)."),
    out: Path = typer.Option(None, help="Folder for stats.json, contact_sheet.png and maps (default: WORLD/stats)."),
    tasks: int = typer.Option(300, help="Random starts per scan for the calibration figures."),
    seed: int = typer.Option(0, help="Fixes the random starts."),
) -> None:
    """Per-scan sizes, box counts, images without depth and calibration figures; a contact sheet and maps."""
    w = open_world(world)
    w.require_scans()
    out = out or world / "stats"
    console.print(f"World statistics of [bold]{world}[/] into [bold]{out}[/]")
    with progress() as bar:
        task = bar.add_task("scans", total=len(w.scan_names), status="")
        stats = write_world_stats(w, out, tasks, seed, on_scan=lambda name: bar.update(task, advance=1, status=name))
    rows, summary = stats["scans"], stats["by_difficulty"]
    table = number_table(
        "scans",
        ("scan", "difficulty", "images", "positions", "boxes/img", "no box", "no depth", "360° turn", "walk 125"),
    )
    for r in rows:
        table.add_row(r["scan"], w.difficulty(r["scan"]), str(r["images"]), str(r["positions"]),
                      f"{r['boxes_per_image']:.2f}", f"{r['share_without_box']:.2f}",
                      f"{r['share_without_depth']:.3f}", f"{r['turn_360']:.2f}",
                      f"{r['random_walk_125']:.2f}")  # fmt: skip
    console.print(table)
    title = "calibration by difficulty (targets of docs/guides/task.md: turn .90/.89/.56, walk .99/.99/.80)"
    table = number_table(title, ("difficulty", "scans", "360° turn", "walk 125"))
    for level, r in summary.items():
        table.add_row(level, str(r["scans"]), f"{r['turn_360']:.3f}", f"{r['random_walk_125']:.3f}")
    console.print(table)


def bench_world_command(
    preset: str = typer.Option("tiny", help=f"Preset to generate: {' | '.join(PRESETS)}."),
    repeats: int = typer.Option(3, help="Runs; the median is reported."),
    workers: int = typer.Option(2, help="Worker processes."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
) -> None:
    """Time `make-world` for a preset (fresh folder each run); prints the median wall time."""
    times = []
    for r in range(repeats):
        folder = Path(tempfile.mkdtemp(prefix="avos-bench-world-"))
        try:
            start = time.perf_counter()
            make_world(folder / "world", preset, seed=r, workers=workers, executor=executor, ray_address=ray_address)
            times.append(time.perf_counter() - start)
            images = sum(len(list((p / "jpg_rgb").iterdir())) for p in (folder / "world").glob("Home_*"))
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        console.print(f"run {r + 1}: {times[-1]:.1f} s, {images} images")
    median = statistics.median(times)
    console.print(f"make-world --preset {preset} --workers {workers}: median {median:.1f} s over {repeats} runs")
    print(json.dumps({"preset": preset, "workers": workers, "median_s": round(median, 2), "runs_s": times}))


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("make-world")(make_world_command)
    app.command("world-stats")(world_stats_command)
    bench.command("world")(bench_world_command)
