"""`avos report`: the verdict, Tables I–IV, Figs. 3–5, animated episodes and the world's pictures from
evaluation outputs."""

from __future__ import annotations

from pathlib import Path

import typer
from avos.report.build import build_report

from avos_cli.console import console, progress


def report_command(
    runs: list[Path] = typer.Argument(..., help="Output folders of `avos eval` / `avos eval-subtasks` (or above)."),
    out: Path = typer.Option(..., "--out", help="Report folder (report.md, report.html, PNGs, GIFs, data/*.csv)."),
    episodes: bool = typer.Option(True, help="Replay one search episode per method (posters and GIFs)."),
    world_stats: Path = typer.Option(
        None, "--world-stats", help="Output folder of `avos world-stats`: its contact sheet and maps end the report."
    ),
    unpaired: bool = typer.Option(
        False, "--unpaired", help="Compare methods that ran different tasks with Newcombe's unpaired interval."
    ),
) -> None:
    """Write the report: Markdown and one self-contained HTML page."""
    console.print(f"Report of {len(runs)} input folder(s) into [bold]{out}[/]")
    with progress() as bar:
        task = bar.add_task("episodes", total=None, status="")

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, status="methods replayed")

        page = build_report(runs, out, None if episodes else False, update, world_stats, unpaired)
    console.print(f"Wrote {out / 'report.md'} and [bold]{page}[/]")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("report")(report_command)
