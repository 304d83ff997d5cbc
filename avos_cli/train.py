"""`avos train`: the DRQN agent on the search task."""

from __future__ import annotations

from pathlib import Path

import typer
from avos import AvosError
from avos.training import plot_learning_curve, train

from avos_cli.console import console, progress


def train_command(
    store: Path = typer.Option(..., "--store", help="Feature store from `avos cache-features` (one proposal type)."),
    out: Path = typer.Option(None, "--out", help="Run folder to create (config, checkpoints, model.zip, curves)."),
    config: Path = typer.Option(None, "--config", help="configs/quick.yaml (CPU), paper.yaml (GPU) or ci.yaml."),
    set_: list[str] = typer.Option(None, "--set", help="Override a config key, e.g. --set train.total_steps=1000."),
    seeds: int = typer.Option(1, help="Train this many seeds; keep the best on training tasks (the paper: 3)."),
    resume: Path = typer.Option(None, "--resume", help="Continue the run in this folder from its checkpoints."),
    workers: int = typer.Option(1, help="Seeds trained at once, one process each (quick config: 1 per core)."),
) -> None:
    """Train the recurrent dueling DQN on the training split, validating on training-scan tasks."""
    run = resume or out
    if run is None:
        raise typer.BadParameter("give --out RUN for a new run or --resume RUN to continue one.")
    console.print(f"Training into [bold]{run}[/]")
    with progress() as bar:
        tasks: dict[int, int] = {}

        def update(seed: int, p: dict) -> None:
            if seed not in tasks:
                tasks[seed] = bar.add_task(f"seed {seed}", total=None, status="")
            status = (f"success {p['success']:.2f}  val(best) {p['validation']:.2f}  loss {p['loss']:.3f}  "
                      f"ε {p['eps']:.3f}")  # fmt: skip
            bar.update(tasks[seed], completed=p["steps"], status=status)

        summary = train(config, store, run, set_, seeds, resume is not None, update, workers)
    for r in summary["seeds"]:
        console.print(
            f"  seed {r['seed']}: {r['steps']} steps in {r['minutes']:.1f} min, training-task success "
            f"{r['training_task_success']:.3f} (best validation {r['best_validation_success']:.3f})"
        )
    console.print(f"Kept seed {summary['kept_seed']}: [bold]{run / 'model.zip'}[/]")


def curve_command(
    run: Path = typer.Argument(..., help="Run folder of `avos train`."),
) -> None:
    """Plot the learning curve of every seed of a run (SEED/curve.png; `avos train` also does it as it goes)."""
    curves = sorted(run.glob("seed_*/curve.csv"))
    if not curves:
        raise AvosError(f"{run}: no seed_*/curve.csv; give a run folder written by `avos train`.")
    for curve in curves:
        plot_learning_curve(curve, curve.with_suffix(".png"))
        console.print(f"Wrote [bold]{curve.with_suffix('.png')}[/]")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("train")(train_command)
    app.command("curve")(curve_command)
