"""Shared rich console and progress bar for every command."""

from __future__ import annotations

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

console = Console(stderr=True)


def progress() -> Progress:
    """A progress bar in the style of every avos command (on stderr, so stdout stays clean)."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
        console=console,
        transient=False,
    )


def number_table(title: str, columns: tuple[str, ...]) -> Table:
    """A rich table of right-aligned columns (numbers line up), in the style of every avos command."""
    table = Table(title=title)
    for column in columns:
        table.add_column(column, justify="right")
    return table
