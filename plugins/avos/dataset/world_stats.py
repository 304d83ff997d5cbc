"""``avos world-stats``: a world's statistics (:mod:`avos.dataset.stats`), a contact sheet of sample views and
every scan's top-down map, written into one folder (the report's world pictures)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_NAMES
from avos.dataset.stats import by_difficulty, scan_stats
from avos.dataset.world import World
from avos.drawing.sheets import contact_sheet
from avos.drawing.topdown import scan_map
from avos.fileio import write_bytes_atomic, write_json_atomic


def sample_views(world: World, per_scan: int = 4, seed: int = 0) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """Random views of every scan, preferring views with boxes, for :func:`avos.drawing.sheets.contact_sheet`.

    Parameters
    ----------
    world
        The world.
    per_scan
        Views per scan (fewer where a scan has fewer images).
    seed
        Fixes the draw.

    Yields
    ------
    scan, rgb, boxes
        The scan's name, the view's RGB image and its ground-truth boxes; one image is loaded at a time.
    """
    rng = np.random.default_rng(seed)
    for name in world.scan_names:
        scan = world.scan(name)
        with_box = [i for i, b in enumerate(scan.boxes) if len(b)]
        pool = with_box if len(with_box) >= per_scan else list(range(len(scan)))
        for i in rng.choice(pool, size=min(per_scan, len(pool)), replace=False):
            yield name, scan.rgb(int(i)), scan.boxes[int(i)]


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB uint8 image as a PNG, atomically.

    Raises
    ------
    AvosError
        When OpenCV cannot encode it (nothing is written then).
    """
    ok, png = cv2.imencode(".png", rgb[..., ::-1])
    if not ok:
        raise AvosError(f"{path}: OpenCV could not encode the {rgb.shape} {rgb.dtype} picture as PNG; nothing written.")
    write_bytes_atomic(path, png.tobytes())


def write_world_stats(
    world: World, out: Path, tasks: int = 300, seed: int = 0, on_scan: Callable[[str], None] | None = None
) -> dict:
    """Write ``stats.json``, ``map_<scan>.png`` for every scan and ``contact_sheet.png`` into ``out``.

    Parameters
    ----------
    world
        The world (real AVD or ``avos make-world`` output).
    out
        The folder to write into.
    tasks
        Random starts per scan for the calibration figures (:func:`avos.dataset.stats.scan_stats`).
    seed
        Fixes the random starts and the contact sheet's views.
    on_scan
        Called with each scan's name once its statistics and map are written.

    Returns
    -------
    dict
        What ``stats.json`` holds: ``{"scans": [one row per scan], "by_difficulty": {level: figures}}``.

    Raises
    ------
    AvosError
        When the world holds no complete scan, or a picture cannot be encoded.
    """
    rows = []
    for name in world.require_scans():
        scan = world.scan(name)
        rows.append(scan_stats(scan, tasks, seed))
        write_png(out / f"map_{name}.png", scan_map(scan))
        if on_scan is not None:
            on_scan(name)
    stats = {"scans": rows, "by_difficulty": by_difficulty(rows, {s: world.difficulty(s) for s in world.scan_names})}
    write_json_atomic(out / "stats.json", stats)
    write_png(out / "contact_sheet.png", contact_sheet(sample_views(world, seed=seed), INSTANCE_NAMES))
    return stats
