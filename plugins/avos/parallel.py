"""One small executor interface for independent work units (scans, tasks, seeds).

Units must be independent and write their outputs atomically, so any unit can be re-run anywhere.
Local worker processes by default; ``workers=1`` runs in this process (easy to debug and profile).
"""

from __future__ import annotations

import multiprocessing as mp
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, TypeVar

T = TypeVar("T")


def run_units(fn: Callable[..., T], units: Iterable[tuple[Any, ...]], workers: int = 1) -> Iterator[tuple[int, T]]:
    """Run ``fn(*unit)`` for every unit; yield ``(index, result)`` as each finishes.

    Parameters
    ----------
    fn
        A picklable top-level function.
    units
        Argument tuples, one per work unit.
    workers
        Worker processes; 1 runs the units in order in this process.
    """
    units = list(units)
    if workers <= 1 or len(units) <= 1:
        for i, unit in enumerate(units):
            yield i, fn(*unit)
        return
    # "spawn" keeps workers free of the parent's torch/OpenMP thread state.
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(fn, *unit): i for i, unit in enumerate(units)}
        for future in as_completed(futures):
            yield futures[future], future.result()


class _Direct:
    """A channel that hands each item straight to the callback (units run in this process)."""

    def __init__(self, on_progress: Callable[..., None]):
        self.on_progress = on_progress

    def put(self, item: tuple[Any, ...]) -> None:
        self.on_progress(*item)


def _relay(queue, on_progress: Callable[..., None]) -> None:
    """Hand the workers' items to the callback until the None that ends them."""
    while (item := queue.get()) is not None:
        on_progress(*item)


@contextmanager
def progress_channel(on_progress: Callable[..., None] | None, workers: int) -> Iterator[Any]:
    """A picklable channel for :func:`run_units`' units to report progress on: ``channel.put(tuple)`` calls
    ``on_progress(*tuple)`` in this process.

    Parameters
    ----------
    on_progress
        The callback (None: the channel is None, and units report nothing).
    workers
        As given to :func:`run_units`: above 1, the channel is a managed queue that a thread of this process
        relays from; 1, a direct call.
    """
    if on_progress is None or workers <= 1:
        yield None if on_progress is None else _Direct(on_progress)
        return
    manager = mp.get_context("spawn").Manager()
    queue = manager.Queue()
    relay = threading.Thread(target=_relay, args=(queue, on_progress), daemon=True)
    relay.start()
    try:
        yield queue
    finally:
        queue.put(None)
        relay.join()
        manager.shutdown()
