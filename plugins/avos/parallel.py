"""One small executor interface for independent work units (scans, tasks, seeds).

Units must be independent and write their outputs atomically, so any unit can be re-run anywhere.
Local worker processes by default; ``workers=1`` runs in this process (easy to debug and profile).

Ctrl-C (``KeyboardInterrupt``) reaches only this process: the workers ignore it. :func:`run_units` then cancels
the units not started, ends the workers at once (a unit cut short leaves no output that looks whole) and raises
the ``KeyboardInterrupt`` on, so a command stops promptly and keeps the units that finished.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import signal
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
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_ignore_sigint)
    try:
        futures = {pool.submit(fn, *unit): i for i, unit in enumerate(units)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except (KeyboardInterrupt, GeneratorExit):  # Ctrl-C, or the caller stopped reading (its own Ctrl-C)
        stop_now(pool)
        raise
    finally:
        pool.shutdown(wait=True)


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (a worker would print a traceback and go on)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def stop_now(pool: ProcessPoolExecutor) -> None:
    """Cancel the pool's units not started and end its workers without waiting for the running ones.

    Parameters
    ----------
    pool
        The executor; shut down on return.
    """
    for process in list((pool._processes or {}).values()):  # no public way to end workers before Python 3.14
        process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)  # the pool sees its workers gone and fails what is left


class _Reporter:
    """One unit's progress callback across processes: ``reporter(*args)`` puts ``(key, *args)`` on the queue."""

    def __init__(self, queue, key: Any):
        self.queue, self.key = queue, key

    def __call__(self, *args: Any) -> None:
        self.queue.put((self.key, *args))


def _relay(queue, on_progress: Callable[..., None]) -> None:
    """Hand the workers' items to the callback until the None that ends them."""
    while (item := queue.get()) is not None:
        on_progress(*item)


@contextmanager
def progress_channel(
    on_progress: Callable[..., None] | None, workers: int
) -> Iterator[Callable[[Any], Callable[..., None] | None]]:
    """Progress callbacks for :func:`run_units`' units: ``reporter(key)`` is a picklable callback whose
    ``callback(*args)`` calls ``on_progress(key, *args)`` in this process.

    Parameters
    ----------
    on_progress
        The callback (None: every ``reporter(key)`` is None, and units report nothing).
    workers
        As given to :func:`run_units`: above 1, the callbacks put on a managed queue that a thread of this
        process relays from; 1, they call ``on_progress`` directly.
    """
    if on_progress is None or workers <= 1:
        yield lambda key: None if on_progress is None else functools.partial(on_progress, key)
        return
    manager = mp.get_context("spawn").Manager()
    queue = manager.Queue()
    relay = threading.Thread(target=_relay, args=(queue, on_progress), daemon=True)
    relay.start()
    try:
        yield lambda key: _Reporter(queue, key)
    finally:
        queue.put(None)
        relay.join()
        manager.shutdown()
