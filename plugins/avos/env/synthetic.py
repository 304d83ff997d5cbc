"""Random feature stores with realistic shapes, for tests, examples and benchmarks (no images, no models).

A synthetic scan is a grid of 11 × 11 positions (a few left out) × 12 headings ≈ 1450 images, with D = 1280
float16 embeddings and about three distinct proposal crops per image, as with ground-truth proposals. The
contents are random: what they say does not matter for speed or for the environment's rules.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, image_name
from avos.env.tables import SearchTables, tables_from_features
from avos.store import ARRAY_DTYPES, ScanFeatures, write_scan_features, write_store_info

HEADINGS = 12
GRID_SPACING_M = 0.4


def grid_pose_graph(side: int, holes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A pose graph on a ``side`` × ``side`` grid of positions with 12 headings each.

    Image ``p * 12 + h`` is position ``p`` (row-major) at heading ``h * 30°``. Translations go to the grid
    neighbour nearest the heading's direction (forward/backward) or its perpendicular (left/right); they are
    impossible (-1) off the grid or into a hole (bool [side * side], positions without images).

    Returns
    -------
    moves, positions, headings
        Int32 [N, 6] (over all grid positions, holes included), float32 [N, 2] metres, float32 [N] radians.
    """
    n_pos = side * side
    x, z = np.divmod(np.arange(n_pos), side)
    headings = np.arange(HEADINGS) * (2 * np.pi / HEADINGS)
    cardinal = np.round(headings / (np.pi / 2)).astype(int) % 4  # 0: +x, 1: +z, 2: -x, 3: -z
    step = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)])

    def neighbour(direction: np.ndarray) -> np.ndarray:
        nx, nz = x[:, None] + step[direction, 0], z[:, None] + step[direction, 1]
        inside = (nx >= 0) & (nx < side) & (nz >= 0) & (nz < side)
        target = np.where(inside, nx * side + nz, 0)
        ok = inside & ~holes[target]
        return np.where(ok, target * HEADINGS + np.arange(HEADINGS), -1)

    rotate = np.arange(n_pos)[:, None] * HEADINGS
    moves = np.stack(
        [
            neighbour(cardinal),  # forward
            neighbour((cardinal + 2) % 4),  # backward
            neighbour((cardinal + 1) % 4),  # left
            neighbour((cardinal + 3) % 4),  # right
            rotate + (np.arange(HEADINGS) + 1) % HEADINGS,  # rotate_ccw
            rotate + (np.arange(HEADINGS) - 1) % HEADINGS,  # rotate_cw
        ],
        axis=-1,
    ).reshape(-1, 6)
    positions = np.repeat(np.stack([x, z], axis=1) * GRID_SPACING_M, HEADINGS, axis=0)
    return moves.astype(np.int32), positions.astype(np.float32), np.tile(headings, n_pos).astype(np.float32)


def synthetic_scan_features(
    scan: str, side: int = 11, dim: int = 1280, rng: np.random.Generator | None = None
) -> ScanFeatures:
    """One scan's features with random contents on a grid pose graph (see the module docstring).

    A few grid positions are holes (positions left out of the scan, renumbered away); 10–18 instances are
    present; each image has 0–6 proposals, each class's top box is one of them; a class is in view in about
    a tenth of the images of the scan, and declarable in about half of those.
    """
    rng = rng or np.random.default_rng(0)
    holes = rng.random(side * side) < 0.08
    moves, positions, headings = grid_pose_graph(side, holes)
    keep = np.repeat(~holes, HEADINGS)
    renumber = np.cumsum(keep) - 1
    moves = np.where(moves >= 0, renumber[np.maximum(moves, 0)], -1)[keep].astype(np.int32)
    positions, headings = positions[keep], headings[keep]
    n = len(moves)
    proposals = rng.integers(0, 7, n)
    first_crop = np.concatenate([[0], np.cumsum(proposals)[:-1]])
    pick = (rng.random((n, NUM_INSTANCES)) * proposals[:, None]).astype(np.int64)
    crop_index = np.where(proposals[:, None] > 0, first_crop[:, None] + pick, -1).astype(np.int32)
    has_box = crop_index >= 0
    objects = np.where(
        has_box[..., None],
        np.concatenate([rng.random((n, NUM_INSTANCES, 2)), rng.random((n, NUM_INSTANCES, 2)) * [0.2, 1.0]], -1),
        [-1.0, -1.0, -1.0, 0.0],
    )
    boxes = rng.random((n, NUM_INSTANCES, 4)) * [1920, 1080, 1920, 1080]
    present = np.zeros(NUM_INSTANCES, bool)
    present[rng.choice(NUM_INSTANCES, rng.integers(10, 19), replace=False)] = True
    in_view = present & (rng.random((n, NUM_INSTANCES)) < 0.1)
    home, number = int(scan.split("_")[1]), int(scan.split("_")[2])
    return ScanFeatures(
        scan=scan,
        path=Path(scan),
        manifest={},
        image_names=[image_name(0, home, number, i + 1) + ".jpg" for i in range(n)],
        objects=objects.astype(np.float32),
        top_boxes=np.where(has_box[..., None], np.sort(boxes, axis=-1), -1).astype(np.float32),
        view=rng.standard_normal((n, dim), dtype=np.float32).astype(np.float16),
        crop_index=crop_index,
        crops=rng.standard_normal((int(proposals.sum()), dim), dtype=np.float32).astype(np.float16),
        declarable=in_view & has_box & (rng.random((n, NUM_INSTANCES)) < 0.5),
        in_view=in_view,
        moves=moves,
        positions=positions,
        headings=headings,
        present_names=[INSTANCE_NAMES[row] for row in np.flatnonzero(present)],
    )


def synthetic_tables(num_scans: int = 17, side: int = 11, dim: int = 1280, seed: int = 0) -> SearchTables:
    """In-memory :class:`SearchTables` of ``num_scans`` synthetic scans, all in the ``train`` split."""
    rng = np.random.default_rng(seed)
    scans = [f"Home_{i + 1:03d}_1" for i in range(num_scans)]
    features = [synthetic_scan_features(scan, side, dim, rng) for scan in scans]
    info = {"proposals": "gt", "splits": {"train": {scan: "" for scan in scans}}}
    return tables_from_features(features, info, Path("<synthetic store>"))


def write_synthetic_store(
    store_dir: str | Path, splits: dict[str, list[str]], side: int = 4, dim: int = 16, seed: int = 0
) -> Path:
    """Write a synthetic feature store to ``store_dir`` (proposals ``gt``, embedding model ``synthetic``).

    Parameters
    ----------
    store_dir
        The store folder to write.
    splits
        Split name → its scans (``Home_001_1``, ...): one synthetic scan is written per scan named.
    side, dim, seed
        Grid side, embedding width and the seed of the contents.
    """
    store_dir = Path(store_dir)
    rng = np.random.default_rng(seed)
    settings = {"proposals": "gt", "embedding_model": "synthetic"}
    for scan in dict.fromkeys(s for scans in splits.values() for s in scans):
        f = synthetic_scan_features(scan, side, dim, rng)
        arrays = {name: getattr(f, name) for name in ARRAY_DTYPES}
        write_scan_features(store_dir / scan, scan, f.image_names, arrays, settings, f.present_names)
    info = {**settings, "splits": {name: {scan: "" for scan in scans} for name, scans in splits.items()}}
    write_store_info(store_dir, info)
    return store_dir
