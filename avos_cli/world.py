"""`avos make-world`, `avos world-stats` and `avos bench world`."""

from __future__ import annotations

import typer


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
