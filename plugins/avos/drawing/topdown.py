"""Top-down maps of a scan: walls, furniture and objects (synthetic scans) and the robot's positions.

Furniture carries its full name, centred in its rectangle (turned upright in a tall, narrow one) and drawn on a
light halo so it stays readable over walls and dots; a legend (:func:`legend_image`) says what every mark is.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

PIXELS_PER_METRE = 60  # the env's render (its map panel is small: the map is fitted into it)
MAP_PIXELS_PER_METRE = 100  # a scan's map on its own (`avos world-stats`), large enough for the labels
MARGIN = 0.4  # metres
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_SCALE = 0.45
LEGEND_SCALE = 0.5

BACKGROUND, HALO = (250, 250, 250), (250, 250, 245)
# each mark: (legend text, how the legend shows it, RGB colour); drawing and legend both read these
MARKS = {
    "room": ("room", "fill", (236, 236, 230)),
    "rug": ("rug", "fill", (215, 225, 235)),
    "furniture": ("furniture (named)", "fill", (170, 150, 125)),
    "wall": ("wall", "line", (40, 40, 40)),
    "clutter": ("clutter", "dot", (140, 140, 140)),
    "camera": ("camera position", "dot", (90, 140, 220)),
    "path": ("path so far", "line", (40, 160, 60)),
    "object": ("object", "dot", (200, 120, 20)),
    "target": ("target object", "big dot", (220, 30, 30)),
    "pose": ("robot pose and heading", "arrow", (20, 20, 200)),
}
LABEL_COLOUR = (35, 25, 15)


def read_layout(scan_dir: str | Path) -> dict | None:
    """A synthetic scan's ``synthetic_layout.json`` (walls, furniture, objects), or None for other scans."""
    path = Path(scan_dir) / "synthetic_layout.json"
    return json.loads(path.read_text()) if path.is_file() else None


def draw_label(img: np.ndarray, text: str, box: tuple[int, int, int, int], scale: float = LABEL_SCALE) -> None:
    """Write ``text`` centred in pixel box ``(x0, y0, x1, y1)`` of ``img`` (in place), on a halo; upright
    (reading upwards) when the box is taller than wide and the text does not fit across it."""
    (w, h), _ = cv2.getTextSize(text, FONT, scale, 1)
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    upright = w > x1 - x0 - 4 and y1 - y0 > x1 - x0
    # upright text: turn the map a quarter clockwise, write across it, turn it back
    canvas = np.ascontiguousarray(np.rot90(img, -1)) if upright else img
    if upright:
        cx, cy = img.shape[0] - 1 - cy, cx
    origin = (cx - w // 2, cy + h // 2)
    for dx, dy in ((-1, -1), (-1, 1), (1, -1), (1, 1), (0, 0)):  # a thicker stroke would space letters wider
        ink = LABEL_COLOUR if dx == dy == 0 else HALO
        cv2.putText(canvas, text, (origin[0] + dx, origin[1] + dy), FONT, scale, ink, 1, cv2.LINE_AA)
    if upright:
        img[:] = np.rot90(canvas)


def _swatch(img: np.ndarray, shape: str, colour, x: int, y: int) -> None:
    """A mark's sample in the 24×14 px box whose left middle is (x, y)."""
    if shape == "fill":
        cv2.rectangle(img, (x, y - 7), (x + 24, y + 7), colour, -1)
        cv2.rectangle(img, (x, y - 7), (x + 24, y + 7), (120, 120, 120), 1)
    elif shape == "line":
        cv2.line(img, (x, y), (x + 24, y), colour, 3)
    elif shape == "arrow":
        cv2.circle(img, (x + 6, y), 5, colour, -1)
        cv2.arrowedLine(img, (x + 6, y), (x + 24, y), colour, 2, tipLength=0.4)
    else:
        cv2.circle(img, (x + 12, y), 6 if shape == "big dot" else 3, colour, -1)


def legend_image(marks: Sequence[str] = tuple(MARKS), height: int = 0) -> np.ndarray:
    """An RGB legend of ``marks`` (keys of :data:`MARKS`), one per line, at least ``height`` pixels tall.

    Parameters
    ----------
    marks
        Which marks to explain, in order; by default all of them (those of the env's frames).
    height
        The legend is padded to this height (to stand beside a map).

    Returns
    -------
    np.ndarray
        uint8 [H, W, 3].
    """
    line = 22
    width = 40 + max(cv2.getTextSize(MARKS[m][0], FONT, LEGEND_SCALE, 1)[0][0] for m in marks) + 10
    img = np.full((max(height, line * len(marks) + 12), width, 3), BACKGROUND, np.uint8)
    for k, mark in enumerate(marks):
        text, shape, colour = MARKS[mark]
        y = 16 + k * line
        _swatch(img, shape, colour, 8, y)
        cv2.putText(img, text, (40, y + 5), FONT, LEGEND_SCALE, (30, 30, 30), 1, cv2.LINE_AA)
    return img


def draw_topdown(
    xz: np.ndarray,
    headings: np.ndarray,
    layout: dict | None = None,
    pose: int | None = None,
    target: int | None = None,
    path: list[int] | None = None,
    legend: bool = False,
    pixels_per_metre: int = PIXELS_PER_METRE,
) -> np.ndarray:
    """An RGB map of a scan, x to the right and z down.

    Parameters
    ----------
    xz
        [N, 2] camera positions on the floor in metres, per image (NaN where unknown).
    headings
        [N] headings in radians.
    layout
        A synthetic scan's layout (:func:`read_layout`): adds walls, furniture (with its names), clutter and
        objects.
    pose
        An image index to mark with the camera's position and heading.
    target
        An instance id whose objects are drawn larger, in red.
    path
        Image indices of a trajectory, drawn as a line.
    legend
        Add a legend of the marks drawn, to the right of the map.
    pixels_per_metre
        The map's scale.
    """
    ok = np.isfinite(xz).all(1)
    if layout:
        b = layout["apartment"]["bounds"]
        lo, hi = np.array([b["x0"], b["z0"]]), np.array([b["x1"], b["z1"]])
    else:
        lo, hi = xz[ok].min(0), xz[ok].max(0)
    lo, hi = lo - MARGIN, hi + MARGIN
    size = np.ceil((hi - lo) * pixels_per_metre).astype(int)
    img = np.full((size[1], size[0], 3), BACKGROUND, np.uint8)
    drawn: list[str] = []

    def colour(mark: str):
        if mark not in drawn:
            drawn.append(mark)
        return MARKS[mark][2]

    def px(x: float, z: float) -> tuple[int, int]:
        return int((x - lo[0]) * pixels_per_metre), int((z - lo[1]) * pixels_per_metre)

    def rect(r: dict, mark: str) -> None:
        cv2.rectangle(img, px(r["x0"], r["z0"]), px(r["x1"], r["z1"]), colour(mark), -1)

    labels = []
    if layout:
        for room in layout["apartment"]["rooms"]:
            rect(room, "room")
        for rug, _ in layout["arrangement"]["rugs"]:
            rect(rug, "rug")
        for f in layout["arrangement"]["furniture"]:
            rect(f["rect"], "furniture")
            r = f["rect"]
            labels.append((f["kind"].replace("_", " "), (*px(r["x0"], r["z0"]), *px(r["x1"], r["z1"]))))
        for w in layout["apartment"]["walls"]:
            cv2.line(img, px(w["x0"], w["z0"]), px(w["x1"], w["z1"]), colour("wall"), 4)
        for c in layout["arrangement"]["clutter"]:
            cv2.circle(img, px(c["x"], c["z"]), 2, colour("clutter"), -1)
    for p in np.unique(np.round(xz[ok], 3), axis=0):
        cv2.circle(img, px(*p), 2, colour("camera"), -1)
    if path:
        pts = np.array([px(*xz[i]) for i in path if ok[i]], np.int32)
        cv2.polylines(img, [pts], False, colour("path"), 2)
    if layout:
        for o in layout["arrangement"]["objects"]:
            big = o["instance"] == target
            cv2.circle(img, px(o["x"], o["z"]), 6 if big else 3, colour("target" if big else "object"), -1)
    if pose is not None and ok[pose]:
        x, z = xz[pose]
        h = headings[pose]
        tip = px(x + 0.35 * np.cos(h), z + 0.35 * np.sin(h))
        cv2.circle(img, px(x, z), 6, colour("pose"), -1)
        cv2.arrowedLine(img, px(x, z), tip, colour("pose"), 2, tipLength=0.4)
    for text, box in labels:  # last, so that no dot hides a name
        draw_label(img, text, box)
    if not legend:
        return img
    key = legend_image(drawn, img.shape[0])
    img = np.pad(img, ((0, key.shape[0] - img.shape[0]), (0, 0), (0, 0)), constant_values=BACKGROUND[0])
    return np.hstack([img, key])


def scan_map(scan) -> np.ndarray:
    """The map of a :class:`~avos.dataset.Scan` on its own: every camera position, its layout (synthetic
    scans) with furniture names, and a legend, at :data:`MAP_PIXELS_PER_METRE`."""
    xz = scan.positions[:, [0, 2]] / 1000.0  # millimetres in the AVD files
    return draw_topdown(xz, scan.headings, read_layout(scan.path), legend=True, pixels_per_metre=MAP_PIXELS_PER_METRE)
