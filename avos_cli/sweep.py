"""`avos sweep` and `avos sweep-report`: hyperparameter search with Optuna (TPE, median pruning, SQLite)."""

from __future__ import annotations

from pathlib import Path

import typer
from avos.report.tables import Table

from avos_cli.console import console
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def sweep_command(
    config: Path = typer.Option(..., "--config", help="The config trials start from (trial 0 trains it as given)."),
    space: Path = typer.Option(
        ..., "--space", help="Space file: dotted config keys with {low, high[, log, type: int]} or {choices}."
    ),
    store: Path = typer.Option(..., "--store", help="Feature store every trial trains and validates on."),
    trials: int = typer.Option(..., "--trials", min=1, help="Finished trials wanted (complete or pruned)."),
    minutes: float = typer.Option(None, "--minutes", min=0.01, help="Each trial's time bound (else the config's)."),
    out: Path = typer.Option(..., "--out", help="Sweep folder (study.db, trials/, best.yaml); run again: resumed."),
    workers: int = typer.Option(1, help="Trials trained at once, one process each (train.threads: 1 → 1 per core)."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    set_: list[str] = typer.Option(None, "--set", help="Override a config key for every trial."),
) -> None:
    """Search training settings: TPE proposes, a median pruner stops weak trials from their validation curves,
    the study lives in OUT/study.db; the best trial's config is written as OUT/best.yaml."""
    import optuna
    from avos.sweep import BEST_FILE, sweep

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # each trial gets its own line below
    console.print(f"Sweeping into [bold]{out}[/]")

    def show(t) -> None:
        if t.value is not None:
            console.print(f"  trial {t.number}: validation success {t.value:.3f}  {t.params}")
        else:
            steps = max(t.intermediate_values, default=0)
            console.print(f"  trial {t.number}: pruned at {steps:,} steps  {t.params}")

    study = sweep(config, space, store, trials, out, minutes, set_, workers, show, executor=executor,
                  ray_address=ray_address)  # fmt: skip
    best = study.best_trial
    console.print(f"Best: trial {best.number}, validation success {best.value:.3f}: [bold]{out / BEST_FILE}[/]")


def sweep_report_command(
    sweep: Path = typer.Argument(..., help="A folder written by `avos sweep --out`."),
) -> None:
    """Report a sweep: trials, parameter importances, optimisation history and validation curves (SWEEP/report/)."""
    from avos.report.sweep import build_sweep_report

    report = build_sweep_report(sweep)
    for table in (report.trials, report.importances):
        console.print(_rich(table) if isinstance(table, Table) else table)
    console.print(f"Wrote {report.markdown} and [bold]{report.html}[/]")


def _rich(table: Table):
    """A report table as a rich table, for the terminal."""
    from rich.table import Table as RichTable

    shown = RichTable(title=table.title)
    for k, column in enumerate(table.columns):
        shown.add_column(column, justify="left" if k < table.lead else "right")
    for row in table.rows:
        shown.add_row(*(f"[bold]{c.text}[/]" if c.bold else c.text for c in row))
    return shown


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("sweep")(sweep_command)
    app.command("sweep-report")(sweep_report_command)
