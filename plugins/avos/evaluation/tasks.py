"""Task lists: the reference code's 3-column CSV ``scene,object,start_image``, no header, one task a row.

:func:`make_tasks` draws the fixed lists of the evaluation protocols (docs/guides/task.md, "Baselines and evaluations").
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, TEST_OBJECTS, TRAINING_OBJECTS
from avos.dataset.world import World
from avos.env.search_env import SearchEnv
from avos.env.tasks import Task, check_objects
from avos.fileio import write_text_atomic


def read_tasks(path: str | os.PathLike) -> list[Task]:
    """Read a task list; an error names the file and row of the first malformed task.

    Each row needs three non-empty fields: a scan folder name, one of the 33 instance names and a start
    image's file name. Whether the scan and image exist is checked when an environment uses the list.
    """
    path = Path(path)
    if not path.is_file():
        raise AvosError(f"{path}: task list not found; give a scene,object,start_image CSV file.")
    tasks = []
    with open(path, newline="", encoding="utf-8") as fh:
        for row_no, row in enumerate(csv.reader(fh), start=1):
            if not row or all(not field.strip() for field in row):
                continue
            fields = [field.strip() for field in row]
            if len(fields) != 3 or not all(fields):
                raise AvosError(
                    f"{path}, row {row_no}: expected 3 fields scene,object,start_image, got {len(fields)} "
                    f"({','.join(row)!r}); fix the row."
                )
            scan, target, start = fields
            if target not in INSTANCE_IDS:
                raise AvosError(f"{path}, row {row_no}: unknown object {target!r}; use one of the 33 instance names.")
            tasks.append(Task(scan, target, start))
    if not tasks:
        raise AvosError(f"{path}: the task list has no rows; give at least one scene,object,start_image row.")
    return tasks


def write_tasks(path: str | os.PathLike, tasks: Sequence[Task]) -> None:
    """Write a task list atomically in the reference code's format (no header)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    for task in tasks:
        writer.writerow([task.scan, task.target, task.start])
    write_text_atomic(path, out.getvalue())


class TaskSource(Protocol):
    """What task lists are drawn from: loaded tables (:class:`~avos.env.tables.SearchTables`) or an AVD world
    (:class:`~avos.dataset.world.World`); both give the same lists."""

    def scan_in_view(self, scan: str) -> tuple[list[str], np.ndarray]: ...

    def scan_targets(self, scan: str, in_view: np.ndarray) -> np.ndarray: ...


def make_tasks(
    source: TaskSource,
    scans: Sequence[str],
    objects: Sequence[str],
    starts_per_pair: int,
    seed: int,
    target_in_view: bool = False,
) -> list[Task]:
    """A fixed task list: ``starts_per_pair`` random start images per (scan, object present in it).

    Parameters
    ----------
    source
        The loaded store or an AVD world: both give the same list. A scan's targets are its present
        instances (``present_instance_names.txt``) in view somewhere in it; its ``in_view`` (or the world's
        ground-truth boxes) decides which images show them.
    scans, objects
        Scan names (of ``source``) and instance names, in the order the tasks are listed.
    starts_per_pair
        Start images per pair: 100 for the search protocol, 50 for approaching (docs/guides/task.md, "Baselines and
        evaluations"); drawn without replacement while the scan has enough candidate images.
    seed
        Fixes the draw.
    target_in_view
        Draw only start images that show a ground-truth box of the object's group (approaching tasks).
    """
    rng = np.random.default_rng(seed)
    rows = [INSTANCE_IDS[name] - 1 for name in check_objects(objects)]
    tasks = []
    for scan in scans:
        names, in_view = source.scan_in_view(scan)
        targets = source.scan_targets(scan, in_view)
        for name, row in zip(objects, rows, strict=True):
            if row not in targets:
                continue
            candidates = np.flatnonzero(in_view[:, row]) if target_in_view else np.arange(len(names))
            replace = len(candidates) < starts_per_pair
            for i in rng.choice(candidates, starts_per_pair, replace=replace):
                tasks.append(Task(scan, name, names[i]))
    return tasks


# starts per (scan, object) and whether they show the target (docs/guides/task.md, "Baselines and evaluations")
TASK_KINDS = {"search": (100, False), "approach": (50, True)}


def validation_tasks(tables, count: int, seed: int, kind: str = "search") -> list[Task]:
    """Fixed tasks with the training objects on the validation scans: what every choice by validation reads.

    The scans are those of :attr:`~avos.env.tables.SearchTables.validation`: the store's held-out validation
    split, or its training scans when it has none. Test scans are never drawn.

    Parameters
    ----------
    tables
        Loaded tables holding those scans (:func:`~avos.env.tables.load_validation_tables`).
    count
        How many tasks (``approach``: at least this many, the same number of starts for every pair).
    seed
        Fixes the draw; the same seed gives the same tasks to every run or setting compared.
    kind
        ``search``: a random scan, training object present in it and start image per task, drawn as training
        draws its episodes. ``approach``: starts that show the target, as the termination and approaching
        protocols use (:func:`make_tasks` over the validation scans).
    """
    if kind not in TASK_KINDS:
        raise AvosError(f"unknown task kind {kind!r}; use one of {', '.join(TASK_KINDS)}.")
    split = tables.validation.split
    if kind == "approach":
        scans = tables.split_scans(split)
        rows = {INSTANCE_IDS[name] - 1 for name in TRAINING_OBJECTS}
        pairs = sum(len(rows & set(tables.scan_targets(s, None).tolist())) for s in scans)
        if not pairs:
            raise AvosError(f"{tables.path}: no training object is present in the {split} scans; no validation tasks.")
        per_pair = -(-count // pairs)
        return make_tasks(tables, scans, TRAINING_OBJECTS, per_pair, seed, target_in_view=True)
    env = SearchEnv(tables, split=split)
    env.reset(seed=seed + 10_000)
    tasks = []
    for _ in range(count):
        _, info = env.reset()
        tasks.append(Task(info["scan"], info["target"], info["image"]))
    return tasks


def make_test_tasks(
    world: World, kind: str = "search", per_pair: int | None = None, seed: int = 0, split: str = "test"
) -> tuple[list[Task], list[str]]:
    """The task list of ``avos make-tasks``: starts per (scan of ``split``, object of its kind present in it).

    Parameters
    ----------
    world
        The AVD-format world; its test scans (:meth:`~avos.dataset.world.World.test_scans`) are used, or those of
        ``split``.
    kind
        ``search`` (random starts, 100 per pair by default) or ``approach`` (starts with the target in view, 50).
    per_pair
        Starts per pair instead of the kind's default.
    seed
        Fixes the draw.
    split
        ``test`` (both test scenarios), or one split of the world: a test split's tasks are for the test objects,
        any other's (the training scans, say, whose success shows what the agent learnt of its own scans) for the
        training objects.

    Returns
    -------
    tasks, scans
        The tasks (:func:`make_tasks` over the split's objects) and the scans they were drawn in.

    Raises
    ------
    AvosError
        For an unknown kind or split, or a world without scans in it.
    """
    if kind not in TASK_KINDS:
        raise AvosError(f"--kind {kind!r}: use search or approach.")
    default_per_pair, in_view = TASK_KINDS[kind]
    scans = world.test_scans() if split == "test" else world.split(split)
    if not scans:
        which = "test_arrangement/test_apartment" if split == "test" else split
        raise AvosError(f"{world.root}: no {split} scans in its splits; give a world with {which} scans.")
    objects = TEST_OBJECTS if split.startswith("test") else TRAINING_OBJECTS
    return make_tasks(world, scans, objects, per_pair or default_per_pair, seed, target_in_view=in_view), scans
