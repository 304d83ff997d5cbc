"""Write docs/reference/cli.md, the CLI reference, from the Typer app (``python docs/make_cli_page.py``).

``tests/test_docs.py`` checks that the committed page is what this script writes now.
"""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from typer.cli import get_docs_for_click
from typer.core import MARKUP_MODE_KEY

from avos_cli import CONFIGS
from avos_cli.main import app

PAGE = Path(__file__).resolve().parent / "reference" / "cli.md"
NOTE = (
    "Every `avos` command with its arguments and options, as `avos COMMAND --help` prints them. This page is "
    "generated from the Typer app by `python docs/make_cli_page.py`; a test fails when it is out of date."
)


def cli_page() -> str:
    """The page's Markdown: typer's ``utils docs`` output with a note under the title and the repository's paths
    (defaults such as ``bench learn --config``) written relative to it."""
    command = typer.main.get_command(app)
    ctx = typer.Context(command, obj={MARKUP_MODE_KEY: app.rich_markup_mode})
    text = get_docs_for_click(obj=command, ctx=ctx, name="avos", title="CLI reference").strip() + "\n"
    title, rest = text.split("\n", 1)
    root = f"{CONFIGS.parent}/"
    return f"{title}\n\n{NOTE}\n{rest}".replace(root, "")


if __name__ == "__main__":
    PAGE.write_text(cli_page())
    sys.stdout.write(f"Wrote {PAGE}\n")
