"""Contact sheets: a grid of sample views with their ground-truth boxes."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

TILE_WIDTH = 320


def draw_boxes(rgb: np.ndarray, boxes: np.ndarray, names: Sequence[str], colour=(255, 220, 0)) -> np.ndarray:
    """A copy of ``rgb`` with boxes ``[k, >=5]`` (xmin, ymin, xmax, ymax, id, ...), each labelled with
    ``names[id - 1]``."""
    out = rgb.copy()
    for x0, y0, x1, y1, inst in boxes[:, :5].astype(int):
        cv2.rectangle(out, (x0, y0), (x1, y1), colour, 1)
        cv2.putText(out, names[inst - 1][:14], (x0, max(y0 - 2, 8)), cv2.FONT_HERSHEY_PLAIN, 0.7,
                    colour, 1, cv2.LINE_AA)  # fmt: skip
    return out


def contact_sheet(
    views: Iterable[tuple[str, np.ndarray, np.ndarray]], names: Sequence[str], columns: int = 4
) -> np.ndarray:
    """A grid of views, boxes drawn and named, each tile's caption in its corner.

    Parameters
    ----------
    views
        ``(caption, rgb, boxes)`` per tile, in reading order: an RGB uint8 image and its boxes as
        :func:`draw_boxes` takes them. Read one at a time, so an iterator keeps one full-size image in memory.
    names
        Instance names, ``names[id - 1]`` for instance ``id``.
    columns
        Tiles per row; the last row is padded with black tiles.

    Returns
    -------
    np.ndarray
        uint8 [H, W, 3], tiles :data:`TILE_WIDTH` pixels wide.
    """
    tiles = []
    for caption, rgb, boxes in views:
        rgb = draw_boxes(rgb, boxes, names)
        h = int(rgb.shape[0] * TILE_WIDTH / rgb.shape[1])
        tile = cv2.resize(rgb, (TILE_WIDTH, h), interpolation=cv2.INTER_AREA)
        cv2.putText(tile, caption, (4, 14), cv2.FONT_HERSHEY_PLAIN, 1.0, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, 0), (0, 0))) for t in tiles]
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    return np.vstack([np.hstack(tiles[r : r + columns]) for r in range(0, len(tiles), columns)])
