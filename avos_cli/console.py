"""Shared rich console and progress bar for every command."""

from __future__ import annotations

import os
from typing import IO

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.rule import Rule
from rich.table import Table

UNCUT_WIDTH = 10_000  # columns when the output is a file or a pipe: no table is cut, no line wrapped
RULE_WIDTH = 100  # a section line's length there


class AvosConsole(Console):
    """A rich console whose section lines (:meth:`rule`) stay :data:`RULE_WIDTH` long at unlimited width."""

    def rule(self, title="", *, characters: str = "─", style="rule.line", align="center") -> None:
        line = Rule(title, characters=characters, style=style, align=align)
        self.print(line, width=RULE_WIDTH if self.width >= UNCUT_WIDTH else None)


def make_console(file: IO[str] | None = None) -> Console:
    """The console every command prints to: stderr (or ``file``), so stdout stays clean.

    In a terminal it takes the terminal's width. Written to a file or a pipe it is plain text of unlimited
    width, so tables come out whole (rich would otherwise cut them at 80 columns); ``COLUMNS`` still sets a
    width when given.
    """
    console = AvosConsole(stderr=file is None, file=file)
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console = AvosConsole(stderr=file is None, file=file, width=UNCUT_WIDTH)
    return console


console = make_console()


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
