"""What an executor costs per unit: empty units through :func:`avos.parallel.run_units`, locally and on Ray."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

from avos.parallel import run_units


def empty_unit(i: int) -> int:
    """A work unit that does nothing: what is left of its time is the executor's."""
    return i


@dataclass
class Overhead:
    """One executor's cost: its start, the first unit's latency and each further unit's time (medians)."""

    executor: str
    start_seconds: float  # Ray's start (or connection), once per process; the local pool starts in its first unit
    first_unit_seconds: float  # from the call to the first result: worker processes started, one unit run
    per_unit_ms: float  # each further unit, the workers busy with empty units


def unit_overhead(
    executor: str, units: int = 200, workers: int = 2, repeats: int = 3, ray_address: str | None = None
) -> Overhead:
    """Time ``units`` empty units ``repeats`` times through :func:`avos.parallel.run_units`.

    Parameters
    ----------
    executor, workers, ray_address
        As for :func:`avos.parallel.run_units` (Ray: a local Ray of every core, unless an address is given).
    units
        Empty units per repeat (at least 2).
    repeats
        Timed repeats; the first unit and the per-unit time are their medians. On Ray, the first repeat's first
        unit also starts Ray's worker processes; later repeats reuse them.
    """
    start = time.perf_counter()
    if executor == "ray":
        from avos.parallel_ray import connect

        connect(ray_address)
    start_seconds = time.perf_counter() - start if executor == "ray" else 0.0
    firsts, per_unit = [], []
    for _ in range(repeats):
        called = time.perf_counter()
        done = [time.perf_counter() for _ in run_units(empty_unit, [(i,) for i in range(units)], workers, executor)]
        firsts.append(done[0] - called)
        per_unit.append((done[-1] - done[0]) / (units - 1) * 1000)
    return Overhead(executor, start_seconds, statistics.median(firsts), statistics.median(per_unit))
