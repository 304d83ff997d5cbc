"""The ``avos`` application: every command group registers its commands here."""

from __future__ import annotations

import typer
from avos import AvosError
from rich.markup import escape
from typer.core import TyperGroup

from avos_cli.console import console


class AvosGroup(TyperGroup):
    """Show an :class:`AvosError` as a one-line CLI error (exit code 2), not a traceback."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except AvosError as exc:
            console.print(f"[bold red]Error:[/] {escape(str(exc))}", soft_wrap=True)
            raise typer.Exit(2) from None


app = typer.Typer(
    cls=AvosGroup,
    name="avos",
    help="Active visual object search: explore, approach and terminate on AVD-format scans.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)
bench_app = typer.Typer(cls=AvosGroup, help="Speed benchmarks (medians over repeats).", no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# Each command group is a module with `register(app, bench_app)`.
from avos_cli import baselines, bench_drqn, bench_env, demo, evaluate, perception, report, train, world  # noqa: E402

for group in (world, perception, train, evaluate, baselines, report, demo, bench_drqn, bench_env):
    group.register(app, bench_app)

if __name__ == "__main__":
    app()
