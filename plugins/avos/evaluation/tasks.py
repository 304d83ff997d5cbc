"""Task lists: the reference code's 3-column CSV ``scene,object,start_image``, no header, one task a row."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS
from avos.env.tasks import Task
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
                raise AvosError(
                    f"{path}, row {row_no}: unknown object {target!r}; use one of the 33 instance names."
                )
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
