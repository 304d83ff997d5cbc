"""Contact sheets: a grid of sample views of a world with their ground-truth boxes."""

from __future__ import annotations

import cv2
import numpy as np

from avos.dataset import World
from avos.dataset.instances import INSTANCE_NAMES

TILE_WIDTH = 320


def draw_boxes(rgb: np.ndarray, boxes: np.ndarray, colour=(255, 220, 0)) -> np.ndarray:
    """A copy of ``rgb`` with boxes ``[k, >=5]`` (xmin, ymin, xmax, ymax, id, ...) and their instance names."""
    out = rgb.copy()
    for x0, y0, x1, y1, inst in boxes[:, :5].astype(int):
        cv2.rectangle(out, (x0, y0), (x1, y1), colour, 1)
        cv2.putText(out, INSTANCE_NAMES[inst - 1][:14], (x0, max(y0 - 2, 8)), cv2.FONT_HERSHEY_PLAIN, 0.7,
                    colour, 1, cv2.LINE_AA)  # fmt: skip
    return out


def contact_sheet(world: World, per_scan: int = 4, seed: int = 0, columns: int = 4) -> np.ndarray:
    """Random views (preferring ones with boxes) of every scan, boxes drawn, scan name in the corner."""
    rng = np.random.default_rng(seed)
    tiles = []
    for name in world.scan_names:
        scan = world.scan(name)
        with_box = [i for i, b in enumerate(scan.boxes) if len(b)]
        pool = with_box if len(with_box) >= per_scan else list(range(len(scan)))
        for i in rng.choice(pool, size=min(per_scan, len(pool)), replace=False):
            rgb = draw_boxes(scan.rgb(int(i)), scan.boxes[int(i)])
            h = int(rgb.shape[0] * TILE_WIDTH / rgb.shape[1])
            tile = cv2.resize(rgb, (TILE_WIDTH, h), interpolation=cv2.INTER_AREA)
            cv2.putText(tile, name, (4, 14), cv2.FONT_HERSHEY_PLAIN, 1.0, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, 0), (0, 0))) for t in tiles]
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    return np.vstack([np.hstack(tiles[r : r + columns]) for r in range(0, len(tiles), columns)])
