"""avos.parallel.run_units: results of every unit, and Ctrl-C that stops at once, keeping finished units.

The workers import this module to run its units, so it imports nothing heavy (no CLI)."""

import multiprocessing as mp
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from avos.parallel import run_units

SLOW_S = 30.0


def mark_and_sleep(folder: str, i: int, seconds: float) -> int:
    """A work unit: say it started, sleep, say it finished."""
    (Path(folder) / f"started_{i}").touch()
    time.sleep(seconds)
    (Path(folder) / f"done_{i}").touch()
    return i


def markers(folder: Path, kind: str) -> set[int]:
    return {int(p.name.split("_")[1]) for p in folder.glob(f"{kind}_*")}


def test_every_unit_runs_once_in_any_order(tmp_path):
    units = [(str(tmp_path), i, 0.0) for i in range(5)]
    assert sorted(run_units(mark_and_sleep, units, workers=2)) == [(i, i) for i in range(5)]
    assert sorted(run_units(mark_and_sleep, units, workers=1)) == [(i, i) for i in range(5)]


def interrupt_when_started(folder: Path, count: int) -> None:
    """Send this process Ctrl-C once ``count`` units have started (from a thread). Python's own handler is put
    back first: a shell starts a background job with Ctrl-C ignored, and then no KeyboardInterrupt would come."""
    signal.signal(signal.SIGINT, signal.default_int_handler)

    def watch():
        while len(markers(folder, "started")) < count:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=watch, daemon=True).start()


def test_ctrl_c_cancels_the_units_not_started_and_ends_the_running_ones(tmp_path):
    units = [(str(tmp_path), i, SLOW_S) for i in range(8)]
    interrupt_when_started(tmp_path, 2)
    with pytest.raises(KeyboardInterrupt):
        for _ in run_units(mark_and_sleep, units, workers=2):
            pass
    stopped = time.monotonic()
    assert len(markers(tmp_path, "started")) == 2  # the other six never started
    assert not mp.active_children()  # the two running units were ended, not waited for
    time.sleep(1.0)
    assert len(markers(tmp_path, "started")) == 2 and not markers(tmp_path, "done")
    assert time.monotonic() - stopped < SLOW_S


def test_a_caller_that_stops_reading_stops_the_units(tmp_path):
    units = [(str(tmp_path), 0, 0.0)] + [(str(tmp_path), i, SLOW_S) for i in range(1, 6)]
    results = run_units(mark_and_sleep, units, workers=2)
    assert next(results) == (0, 0)
    start = time.monotonic()
    results.close()  # e.g. Ctrl-C in the caller's loop
    assert time.monotonic() - start < SLOW_S / 2 and not mp.active_children()
    assert markers(tmp_path, "done") == {0}
