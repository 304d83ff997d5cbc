"""`avos train`, `avos curve` and `avos choose`: the agent (DRQN or PQN) on the search task."""

from __future__ import annotations

from pathlib import Path

import typer
from avos import AvosError
from avos.dataset.splits import Validation
from avos.drawing.plots import plot_learning_curve, plot_validation_curves
from avos.training import read_curve, run_curves, train

from avos_cli.console import console, number_table, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def train_command(
    store: Path = typer.Option(
        None, "--store", help="Feature store from `avos cache-features` (one proposal type); --resume: the run's own."
    ),
    out: Path = typer.Option(None, "--out", help="Run folder to create (config, checkpoints, model.zip, curves)."),
    config: Path = typer.Option(
        None, "--config", help="configs/pqn.yaml or quick.yaml (CPU), paper.yaml (GPU) or ci.yaml."
    ),
    set_: list[str] = typer.Option(None, "--set", help="Override a config key, e.g. --set train.total_steps=1000."),
    seeds: int = typer.Option(
        None,
        min=1,
        help="Train this many seeds; keep the best on validation tasks (the paper: 3). Default 1; with --resume, "
        "the run's own, and a larger number adds seeds.",
    ),
    resume: Path = typer.Option(None, "--resume", help="Continue the run in this folder from its checkpoints."),
    workers: int = typer.Option(1, help="Seeds trained at once, one process each (quick config: 1 per core)."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
) -> None:
    """Train the agent (DRQN or PQN, the config's `algorithm`) on the training split, validating on the held-out
    validation scans (on training scans where the store has none)."""
    run = resume or out
    if run is None:
        raise typer.BadParameter("give --out RUN for a new run or --resume RUN to continue one.")
    console.print(f"Training into [bold]{run}[/]")
    with progress() as bar:
        tasks: dict[int, int] = {}

        def update(seed: int, p: dict) -> None:
            if seed not in tasks:
                tasks[seed] = bar.add_task(f"seed {seed}", total=None, status="")
            loss = p["waiting"] or f"loss {p['loss']:.3f}"
            status = f"success {p['success']:.2f}  val(best) {p['validation']:.2f}  {loss}  ε {p['eps']:.3f}"
            bar.update(tasks[seed], completed=p["steps"], status=status)

        summary = train(config, store, run, set_, seeds, resume is not None, update, workers, executor, ray_address)
    console.print(f"  {Validation.from_json(summary['validation']).note}")
    for r in summary["seeds"]:
        console.print(
            f"  seed {r['seed']}: {r['steps']} steps in {r['minutes']:.1f} min, validation success "
            f"{r['training_task_success']:.3f} (best during training {r['best_validation_success']:.3f})"
        )
    console.print(f"Kept seed {summary['kept_seed']}: [bold]{run / 'model.zip'}[/]")


def curve_command(
    runs: list[Path] = typer.Argument(..., help="Run folders of `avos train`."),
    out: Path = typer.Option(None, "--out", help="One PNG of every seed's validation curve (else one per seed)."),
    x: str = typer.Option("minutes", help="With --out: the x axis, 'minutes' (wall clock) or 'steps'."),
) -> None:
    """Plot learning curves: each seed's (SEED/curve.png, as `avos train` does), or with --out every seed of every
    run in one picture."""
    curves = [curve for run in runs for curve in sorted(run.glob("seed_*/curve.csv"))]
    empty = next((run for run in runs if not any(run.glob("seed_*/curve.csv"))), None)
    if empty is not None:
        raise AvosError(f"{empty}: no seed_*/curve.csv; give a run folder written by `avos train`.")
    if x not in ("minutes", "steps"):
        raise typer.BadParameter(f"--x {x!r}: use 'minutes' or 'steps'.")
    if out is not None:
        plot_validation_curves(run_curves(runs), out, x)
        console.print(f"Wrote [bold]{out}[/]")
        return
    for curve in curves:
        plot_learning_curve(read_curve(curve), curve.with_suffix(".png"))
        console.print(f"Wrote [bold]{curve.with_suffix('.png')}[/]")


def choose_command(
    runs: list[Path] = typer.Argument(..., help="Finished run folders of `avos train`, the simplest config first."),
) -> None:
    """Choose among runs (configs) by validation alone: the best mean over seeds of each seed's validation success
    (on the store's validation scans). Test results are never read."""
    from avos.selection import choose_run

    best, results = choose_run(runs)
    numbers = sorted({k for r in results for k in r.seeds})
    first = results[0]
    table = number_table(
        f"validation success ({first.validation_tasks} tasks of the {first.validation['split']} scans, "
        f"train.seed {first.validation_seed})",
        ("run", *(f"seed {k}" for k in numbers), "mean", "kept seed", "chosen"),
    )
    for r in results:
        cells = (f"{r.seeds[k]:.3f}" if k in r.seeds else "–" for k in numbers)
        table.add_row(str(r.run), *cells, f"{r.mean:.3f}", str(r.kept_seed), "✓" if r is best else "")
    console.print(table)
    console.print(f"Chosen: [bold]{best.run}[/] (its kept seed {best.kept_seed} is ours:{best.run})")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("train")(train_command)
    app.command("curve")(curve_command)
    app.command("choose")(choose_command)
