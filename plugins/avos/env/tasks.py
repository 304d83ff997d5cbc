"""Search tasks: a (scan, target, start image) triple, drawn at random for training or read from a list.

Training draws (docs/guides/task.md, "The task"): a uniformly random scan of the split, a uniformly random object of
``objects`` present in it (listed in the scan's present instances and in view somewhere in it: a look-alike
standing there does not make it present), a uniformly random start image. Each draw
consumes exactly three uniforms ``u`` of the episode's generator, mapped by ``floor(u * count)``, so that
one environment and the batched one turn the same generator into the same tasks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, INSTANCE_NAMES, TRAINING_OBJECTS
from avos.env.tables import SearchTables

UNIFORMS_PER_TASK = 3


@dataclass(frozen=True)
class Task:
    """One search task: the scan, the target instance's name and the start image's file name."""

    scan: str
    target: str
    start: str


def check_objects(objects: Sequence[str]) -> list[str]:
    """The object names, each checked against the 33 instance names."""
    for name in objects:
        if name not in INSTANCE_IDS:
            raise AvosError(f"unknown object {name!r}: use one of the 33 instance names, e.g. {INSTANCE_NAMES[0]}.")
    return list(objects)


@dataclass(eq=False)
class TrainingPool:
    """What training draws choose from: scans that hold at least one of the objects, and those objects
    (:meth:`~avos.env.tables.SearchTables.present_rows`).

    Attributes
    ----------
    scans
        Int64 [S']: table positions of the usable scans.
    rows, counts
        Int64 [S', K] class rows present in each usable scan (padded) and how many there are.
    """

    scans: np.ndarray
    rows: np.ndarray
    counts: np.ndarray

    @classmethod
    def build(
        cls, tables: SearchTables, scans: Sequence[str], objects: Sequence[str] = TRAINING_OBJECTS
    ) -> TrainingPool:
        """The pool of ``scans`` (names of loaded scans) and ``objects`` (instance names)."""
        wanted = np.array([INSTANCE_IDS[n] - 1 for n in check_objects(objects)], dtype=np.int64)
        present = {s: np.intersect1d(tables.present_rows(s), wanted) for s in map(tables.scan_index, scans)}
        usable = [s for s, rows in present.items() if len(rows)]
        if not usable:
            raise AvosError(
                f"{tables.path}: none of the scans {', '.join(scans)} shows any of the "
                f"{len(wanted)} search objects; use another split or other objects."
            )
        rows = np.zeros((len(usable), max(len(present[s]) for s in usable)), dtype=np.int64)
        for i, s in enumerate(usable):
            rows[i, : len(present[s])] = present[s]
        counts = np.array([len(present[s]) for s in usable], dtype=np.int64)
        return cls(scans=np.array(usable, dtype=np.int64), rows=rows, counts=counts)

    def sample(self, tables: SearchTables, uniforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start images (global) and target rows of ``len(uniforms)`` tasks from uniforms [k, 3] in [0, 1)."""
        pick = _floor_index(uniforms[:, 0], len(self.scans))
        scan = self.scans[pick]
        rows = self.rows[pick, _floor_index(uniforms[:, 1], self.counts[pick])]
        sizes = tables.offsets[scan + 1] - tables.offsets[scan]
        starts = tables.offsets[scan] + _floor_index(uniforms[:, 2], sizes)
        return starts, rows


def _floor_index(u: np.ndarray, count) -> np.ndarray:
    """``floor(u * count)``, kept below ``count``."""
    return np.minimum((u * count).astype(np.int64), np.asarray(count) - 1)


def task_scans(tasks: Sequence[Task]) -> list[str]:
    """The scans a task list uses, in order of first appearance."""
    return list(dict.fromkeys(task.scan for task in tasks))


def resolve_tasks(tables: SearchTables, tasks: Sequence[Task]) -> tuple[np.ndarray, np.ndarray]:
    """Start images (global) and target rows of a task list; an error names the first bad task."""
    if not tasks:
        raise AvosError("the task list is empty: give at least one scene,object,start_image row.")
    starts = np.empty(len(tasks), dtype=np.int64)
    rows = np.empty(len(tasks), dtype=np.int64)
    for k, task in enumerate(tasks):
        where = f"task {k} ({task.scan}, {task.target}, {task.start})"
        if task.target not in INSTANCE_IDS:
            raise AvosError(f"{where}: unknown object {task.target!r}; use one of the 33 instance names.")
        try:
            scan = tables.scan_index(task.scan)
            starts[k] = tables.image_index(scan, task.start)
        except AvosError as exc:
            raise AvosError(f"{where}: {exc}") from None
        rows[k] = INSTANCE_IDS[task.target] - 1
    return starts, rows
