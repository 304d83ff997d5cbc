"""`--executor local|ray` and `--ray-address`: the options of every command that takes `--workers`."""

from __future__ import annotations

import logging

import typer
from avos.parallel import EXECUTORS, check_executor
from rich.markup import escape

from avos_cli.console import console


class _ConsoleLines(logging.Handler):
    """Log records as dim lines on the command's console (above its progress bars)."""

    def emit(self, record: logging.LogRecord) -> None:
        console.print(f"[dim]{escape(self.format(record))}[/]", soft_wrap=True)


_placement = _ConsoleLines()


def _executor(value: str) -> str:
    check_executor(value)
    if value == "ray":
        from avos.parallel_ray import import_ray

        import_ray()  # without ray installed, say so before anything starts
        # say where each unit ran, a line per unit: on a cluster, which node did what
        logger = logging.getLogger("avos.parallel")
        logger.setLevel(logging.INFO)
        if _placement not in logger.handlers:
            logger.addHandler(_placement)
    return value


EXECUTOR = typer.Option(
    "local",
    "--executor",
    callback=_executor,
    help=f"Where the units run: {' | '.join(EXECUTORS)} (local: --workers processes here; ray: a Ray task per "
    'unit on the cluster at --ray-address, as many at once as it has free CPUs; pip install -e ".\\[ray]").',
)
RAY_ADDRESS = typer.Option(
    None,
    "--ray-address",
    help="With --executor ray: the cluster's head, HOST:PORT (default: $RAY_ADDRESS, else a local Ray started "
    "for this command).",
)
