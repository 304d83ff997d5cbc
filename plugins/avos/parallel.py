"""One small executor interface for independent work units (scans, tasks, seeds).

Units must be independent and write their outputs atomically, so any unit can be re-run anywhere.
Local worker processes by default; ``workers=1`` runs in this process (easy to debug and profile).
``executor="ray"`` runs each unit as a Ray task instead (:mod:`avos.parallel_ray`, the optional ``ray`` extra).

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

from avos import AvosError

T = TypeVar("T")
EXECUTORS = ("local", "ray")


def in_this_process(workers: int, executor: str = "local") -> bool:
    """Whether :func:`run_units` runs the units in this process (so they may share its loaded objects)."""
    return executor == "local" and workers <= 1


def run_units(
    fn: Callable[..., T],
    units: Iterable[tuple[Any, ...]],
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    cpus: float = 1,
    gpus: float = 0,
) -> Iterator[tuple[int, T]]:
    """Run ``fn(*unit)`` for every unit; yield ``(index, result)`` as each finishes.

    Parameters
    ----------
    fn
        A picklable top-level function.
    units
        Argument tuples, one per work unit.
    workers
        Local worker processes; 1 runs the units in order in this process. Ray ignores it: the cluster's free
        resources decide how many units run at once.
    executor
        ``local`` (worker processes of this machine) or ``ray`` (a Ray task per unit).
    ray_address
        With ``ray``: the cluster's address; None takes ``RAY_ADDRESS``, else starts a local Ray for this process.
    cpus, gpus
        With ``ray``: the resources one unit holds (a unit waits for a node with them free).
    """
    units = list(units)
    if executor == "ray":
        from avos.parallel_ray import run_on_ray

        yield from run_on_ray(fn, units, ray_address, cpus, gpus)
        return
    check_executor(executor)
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


def check_executor(executor: str) -> None:
    """Refuse an executor name that is neither ``local`` nor ``ray``."""
    if executor not in EXECUTORS:
        raise AvosError(f"--executor {executor!r}: use one of {', '.join(EXECUTORS)}.")


def check_resources(executor: str, ray_address: str | None, cpus: float, gpus: float, asked_by: str) -> None:
    """Refuse, before any work, units that no node can hold: with ``ray``, no node has ``cpus`` and ``gpus``.

    Parameters
    ----------
    executor, ray_address
        As for :func:`run_units`; the local pool checks nothing.
    cpus, gpus
        One unit's resources.
    asked_by
        The settings that ask for them, for the message (e.g. ``train.device: cuda``).
    """
    check_executor(executor)
    if executor == "ray":
        from avos.parallel_ray import connect, require_node

        require_node(connect(ray_address), cpus, gpus, asked_by)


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
    on_progress: Callable[..., None] | None, workers: int, executor: str = "local", ray_address: str | None = None
) -> Iterator[Callable[[Any], Callable[..., None] | None]]:
    """Progress callbacks for :func:`run_units`' units: ``reporter(key)`` is a picklable callback whose
    ``callback(*args)`` calls ``on_progress(key, *args)`` in this process.

    Parameters
    ----------
    on_progress
        The callback (None: every ``reporter(key)`` is None, and units report nothing).
    workers, executor, ray_address
        As given to :func:`run_units`. Local workers (above 1) put on a managed queue that a thread of this
        process relays from; Ray tasks send to a small actor that a thread polls; in this process the
        callbacks call ``on_progress`` directly.
    """
    if on_progress is None or in_this_process(workers, executor):
        yield lambda key: None if on_progress is None else functools.partial(on_progress, key)
        return
    if executor == "ray":
        from avos.parallel_ray import ray_progress_channel

        with ray_progress_channel(on_progress, ray_address) as reporter:
            yield reporter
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
