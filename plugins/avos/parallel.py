"""One small executor interface for independent work units (scans, tasks, seeds).

Units must be independent and write their outputs atomically, so any unit can be re-run anywhere.
Local worker processes by default; ``workers=1`` runs in this process (easy to debug and profile).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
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
