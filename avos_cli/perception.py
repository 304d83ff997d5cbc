"""`avos train-classifier`, `avos cache-features` and `avos bench features`."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from avos_cli.console import console, number_table, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def train_classifier(
    world: Path = typer.Option(
        ..., help="AVD-format world: background patches from its train scans, accuracy on its test scans."
    ),
    out: Path = typer.Option(
        ..., help="Classifier file to write (an accuracy report goes beside it as FILE.eval.json)."
    ),
    products: Path = typer.Option(None, help="Product images <instance name>/*.png (default: WORLD/products)."),
    seed: int = typer.Option(0, help="Seed of the augmentation, initialisation and batch order."),
    samples: int = typer.Option(30000, help="Synthetic training crops per draw."),
    epochs: int = typer.Option(8, help="Passes over the training crops."),
    eval_images: int = typer.Option(0, help="Test-scan images per scan to measure accuracy on (0: all)."),
) -> None:
    """Train the instance classifier on product images only, then report top-1 on test-scan GT crops."""
    from avos.dataset.world import open_world
    from avos.fileio import write_json_atomic
    from avos.perception.cache import single_thread
    from avos.perception.training import gt_crop_accuracy, train_classifier

    console.print(f"Classifier: [bold]{out}[/]")
    single_thread()
    opened = open_world(world)
    with progress() as bar:
        task = bar.add_task("training", total=epochs, status="")

        def report(stage: str, done: int, total: int) -> None:
            bar.update(task, completed=done, status=stage)

        classifier = train_classifier(
            products or opened.root / "products", opened, out, seed, samples, epochs, report=report
        )
    test_scans = opened.test_scans()
    accuracy = gt_crop_accuracy(classifier, opened, test_scans, eval_images or None)
    write_json_atomic(Path(f"{out}.eval.json"), {"test_scans": test_scans, "accuracy": accuracy})
    title = f"Top-1 on ground-truth crops of {', '.join(test_scans)} (chance {1 / 33:.3f})"
    table = number_table(title, ("difficulty", "boxes", "top-1", "group top-1"))
    for key, row in accuracy.items():
        table.add_row(key, str(row["n"]), f"{row['top1']:.3f}", f"{row['group_top1']:.3f}")
    console.print(table)


def cache_features(
    world: Path = typer.Option(..., help="AVD-format world folder."),
    proposals: str = typer.Option(..., help="gt | selective-search | file."),
    classifier: Path = typer.Option(..., help="Classifier file from `avos train-classifier`."),
    out: Path = typer.Option(..., help="Feature store folder (one per proposal type); resumed if it exists."),
    workers: int = typer.Option(2, help="Worker processes (one scan each)."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    proposals_file: Path = typer.Option(
        None,
        help='For --proposals file: JSON {"<image>.jpg": \\[\\[xmin, ymin, xmax, ymax], ...]} or NPZ of '
        "\\[k, 4] arrays keyed by image name; full-size pixels; every image listed.",
    ),
    embedding: str = typer.Option("efficientnet-lite0", help="efficientnet-lite0 | inception-v3."),
    embedding_weights: Path = typer.Option(None, help="Weights file for --embedding inception-v3."),
) -> None:
    """Compute every image's perception features once and store them (resumable, parallel)."""
    from avos.perception.cache import CacheJob
    from avos.perception.cache import cache_features as build

    console.print(f"Feature store: [bold]{out}[/]")
    job = CacheJob(
        world=str(world),
        proposals=proposals,
        classifier=str(classifier),
        out=str(out),
        proposals_file=str(proposals_file) if proposals_file else None,
        embedding=embedding,
        embedding_weights=str(embedding_weights) if embedding_weights else None,
    )
    with progress() as bar:
        task = bar.add_task(f"cache-features ({proposals})", total=None, status="")

        def on_start(todo: int, done: int) -> None:
            bar.update(task, total=todo, status=f"{done} images already done")

        def on_scan(name: str, count: int, seconds: float) -> None:
            bar.update(task, advance=count, status=f"{name}: {count} images in {seconds:.0f} s")

        summary = build(job, workers, None, on_start, on_scan, executor, ray_address)
    console.print(f"{len(summary['computed'])} scans computed, {len(summary['skipped'])} already done: {out}")


def bench_features(
    world: Path = typer.Option(..., help="World to time on."),
    classifier: Path = typer.Option(..., help="Classifier file."),
    images_per_scan: int = typer.Option(8, help="Images timed per scan."),
    cores: int = typer.Option(2, help="Cores (workers) the projection assumes."),
    json_out: Path = typer.Option(None, "--json", help="Also write the figures to this JSON file."),
) -> None:
    """Seconds per image of each stage; projected cache-features times for this world and the presets of its size.

    Run it on a tiny world for the tiny preset's figure and on a small world for the paper preset's (both 480×270).
    """
    from avos.fileio import write_json_atomic
    from avos.perception.bench import bench_features as run
    from avos.perception.bench import projected_times
    from avos.perception.features import STAGES

    figures = run(str(world), str(classifier), images_per_scan=images_per_scan)
    table = Table(
        title=f"CPU ms per image on one core, {figures['images']} images "
        f"(models load in {figures['load_seconds']:.1f} s)"
    )
    table.add_column("stage")
    for method in figures["methods"]:
        table.add_column(method, justify="right")
    for stage in (*STAGES, "total"):
        table.add_row(stage, *(f"{m['per_image'][stage] * 1000:.1f}" for m in figures["methods"].values()))
    table.add_row("crops / image", *(f"{m['crops_per_image']:.1f}" for m in figures["methods"].values()))
    table.add_row(
        "recall IoU>0.5",
        *(f"{m['recall_iou_0.5']:.3f}" if "recall_iou_0.5" in m else "1" for m in figures["methods"].values()),
    )
    console.print(table)
    projection = Table(title=f"Projected cache-features wall time on {cores} cores")
    projection.add_column("world")
    projection.add_column("images", justify="right")
    for method in figures["methods"]:
        projection.add_column(method, justify="right")
    figures["projected_seconds"] = projected_times(figures, world, cores)
    for name, row in figures["projected_seconds"].items():
        projection.add_row(name, str(row["images"]), *(_duration(row[m]) for m in figures["methods"]))
    console.print(projection)
    if json_out:
        write_json_atomic(json_out, figures)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("train-classifier")(train_classifier)
    app.command("cache-features")(cache_features)
    bench.command("features")(bench_features)
