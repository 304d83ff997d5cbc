"""World statistics: sizes, box counts, depth coverage and the calibration figures (docs/guides/task.md, "The
synthetic world"), from random starts."""

from __future__ import annotations

import numpy as np

from avos.dataset.instances import group_of
from avos.dataset.scan import Scan

BUDGET = 125
ROTATE_CW = 5  # column of rotate_cw in Scan.moves


def _target_visible(scan: Scan) -> dict[int, np.ndarray]:
    """Per present instance: bool [N], the image holds a ground-truth box of the instance's group."""
    return {t: scan.has_box[:, sorted(group_of(t))].any(1) for t in scan.present_ids}


def turn_finds(scan: Scan, start: int, visible: np.ndarray) -> bool:
    """Does a 360° turn at ``start`` show the target?"""
    i = start
    for _ in range(12):
        if visible[i]:
            return True
        i = scan.moves[i, ROTATE_CW]
    return False


def random_walk_finds(scan: Scan, start: int, visible: np.ndarray, rng: np.random.Generator) -> bool:
    """Does a walk of 125 random moves to still-unvisited images (any legal move when none) show the target?"""
    seen = {start}
    i = start
    for _ in range(BUDGET):
        if visible[i]:
            return True
        legal = scan.moves[i][scan.moves[i] >= 0]
        fresh = [j for j in legal if j not in seen]
        i = int(rng.choice(fresh if fresh else legal))
        seen.add(i)
    return bool(visible[i])


def share_without_depth(scan: Scan) -> float:
    """The share of the scan's images whose depth map has no reading at all (every pixel 0)."""
    return float(np.mean([not scan.depth(i).any() for i in range(len(scan))]))


def scan_stats(scan: Scan, tasks: int = 200, seed: int = 0) -> dict:
    """Sizes, boxes, depth coverage and calibration figures of one scan.

    Parameters
    ----------
    scan
        The scan.
    tasks
        Random (start image, present target) pairs for the calibration figures.
    seed
        Fixes the tasks and walks.
    """
    rng = np.random.default_rng(seed)
    n = len(scan)
    counts = np.array([len(b) for b in scan.boxes])
    xz = scan.positions[:, [0, 2]]
    positions = len(np.unique(np.round(xz[np.isfinite(xz).all(1)]), axis=0))
    visible = _target_visible(scan)
    targets = sorted(visible)
    turn = walk = 0
    for _ in range(tasks):
        start = int(rng.integers(n))
        v = visible[targets[int(rng.integers(len(targets)))]]
        turn += turn_finds(scan, start, v)
        walk += random_walk_finds(scan, start, v, rng)
    return {
        "scan": scan.name,
        "images": n,
        "positions": positions,
        "instances": len(targets),
        "boxes_per_image": float(counts.mean()),
        "share_without_box": float((counts == 0).mean()),
        "share_without_depth": share_without_depth(scan),
        "turn_360": turn / tasks,
        "random_walk_125": walk / tasks,
    }


def by_difficulty(rows: list[dict], difficulty: dict[str, str]) -> dict[str, dict]:
    """Means of the per-scan figures over the scans of each difficulty."""
    out = {}
    for level in ("simple", "medium", "hard"):
        mine = [r for r in rows if difficulty.get(r["scan"]) == level]
        if mine:
            out[level] = {
                "scans": len(mine),
                **{k: float(np.mean([r[k] for r in mine])) for k in ("turn_360", "random_walk_125", "boxes_per_image")},
            }
    return out
