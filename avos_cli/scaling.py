"""`avos scaling`: test success against the number of training scans, from the evaluations of several sizes."""

from __future__ import annotations

from pathlib import Path

import typer

from avos_cli.console import console


def scaling_command(
    evaluations: list[Path] = typer.Argument(
        ...,
        help="Output folders of `avos eval` and `avos eval-subtasks --kind termination` (or folders above them), of "
        "every size: on the training, validation and test tasks.",
    ),
    out: Path = typer.Option(..., "--out", help="Folder for scaling.png, scaling.md and scaling.html."),
) -> None:
    """Draw success against the number of training scans (read from each evaluation's store), on the test,
    validation and training scans, with its table and the search outcomes per size."""
    from avos.report.scaling import build_scaling

    console.print(f"Scaling curve of {len(evaluations)} input folder(s) into [bold]{out}[/]")
    page = build_scaling(evaluations, out)
    console.print(f"Wrote {out / 'scaling.png'}, {out / 'scaling.md'} and [bold]{page}[/]")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("scaling")(scaling_command)
