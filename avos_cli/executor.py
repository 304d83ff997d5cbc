"""`--executor local|ray` and `--ray-address`: the options of every command that takes `--workers`."""

from __future__ import annotations

import logging

import typer
from avos.parallel import EXECUTORS, check_executor
from rich.logging import RichHandler

from avos_cli.console import console

_placement = RichHandler(console=console, show_time=False, show_level=False, show_path=False, markup=False)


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
