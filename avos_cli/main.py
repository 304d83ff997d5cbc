"""The ``avos`` application: every command group registers its commands here."""

from __future__ import annotations

from importlib.metadata import version

import typer
from avos import AvosError
from rich.markup import escape
from typer.core import TyperGroup

from avos_cli.console import console

INTERRUPTED = 130  # the exit code of a command stopped by Ctrl-C (128 + SIGINT), as shells expect
KEPT = {  # what a command stopped by Ctrl-C keeps, and how it goes on
    "make-world": "the scans already written are kept; the same command makes the rest",
    "cache-features": "the scans already cached are kept; the same command computes the rest",
    "train": "each seed's last checkpoint is kept; `avos train --resume RUN` goes on from it",
    "demo": "the finished stages are kept; the same command goes on from the stage it stopped in",
    "sweep": "the finished trials are kept in SWEEP/study.db; the same command goes on and redoes the interrupted one",
}
KEPT_ELSE = "what was written before is kept; nothing half-written is left that looks whole"


class AvosGroup(TyperGroup):
    """Show an :class:`AvosError` as a one-line CLI error (exit code 2), not a traceback; stop on Ctrl-C with a
    line saying what is kept (exit code 130)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except AvosError as exc:
            console.print(f"[bold red]Error:[/] {escape(str(exc))}", soft_wrap=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            kept = KEPT.get(ctx.invoked_subcommand, KEPT_ELSE)
            console.print(f"[bold yellow]Stopped (Ctrl-C):[/] units not started are cancelled; {kept}.", soft_wrap=True)
            raise typer.Exit(INTERRUPTED) from None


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


def _print_version(wanted: bool) -> None:
    if wanted:
        typer.echo(f"avos {version('avos')}")
        raise typer.Exit()


@app.callback()
def _options(
    show_version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="Print the installed avos version and exit."
    ),
) -> None:
    """Active visual object search: explore, approach and terminate on AVD-format scans."""


# Each command group is a module with `register(app, bench_app)`.
from avos_cli import (  # noqa: E402
    baselines,
    bench_drqn,
    bench_env,
    bench_eval,
    bench_executor,
    demo,
    evaluate,
    perception,
    report,
    scaling,
    sweep,
    train,
    world,
)

for group in (
    world,
    perception,
    train,
    sweep,
    evaluate,
    baselines,
    report,
    scaling,
    demo,
    bench_drqn,
    bench_env,
    bench_eval,
    bench_executor,
):
    group.register(app, bench_app)

if __name__ == "__main__":
    app()
