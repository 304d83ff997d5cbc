"""Top-down maps of a scan: walls, furniture and objects (synthetic scans) and the robot's positions."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

PIXELS_PER_METRE = 60
MARGIN = 0.4  # metres


def read_layout(scan_dir: str | Path) -> dict | None:
    """A synthetic scan's ``synthetic_layout.json`` (walls, furniture, objects), or None for other scans."""
    path = Path(scan_dir) / "synthetic_layout.json"
    return json.loads(path.read_text()) if path.is_file() else None


def draw_topdown(
    xz: np.ndarray,
    headings: np.ndarray,
    layout: dict | None = None,
    pose: int | None = None,
    target: int | None = None,
    path: list[int] | None = None,
) -> np.ndarray:
    """An RGB map of a scan, x to the right and z down.

    Parameters
    ----------
    xz
        [N, 2] camera positions on the floor in metres, per image (NaN where unknown).
    headings
        [N] headings in radians.
    layout
        A synthetic scan's layout (:func:`read_layout`): adds walls, furniture, clutter and objects.
    pose
        An image index to mark with the camera's position and heading.
    target
        An instance id whose objects are drawn larger, in red.
    path
        Image indices of a trajectory, drawn as a line.
    """
    ok = np.isfinite(xz).all(1)
    if layout:
        b = layout["apartment"]["bounds"]
        lo, hi = np.array([b["x0"], b["z0"]]), np.array([b["x1"], b["z1"]])
    else:
        lo, hi = xz[ok].min(0), xz[ok].max(0)
    lo, hi = lo - MARGIN, hi + MARGIN
    size = np.ceil((hi - lo) * PIXELS_PER_METRE).astype(int)
    img = np.full((size[1], size[0], 3), 250, np.uint8)

    def px(x: float, z: float) -> tuple[int, int]:
        return int((x - lo[0]) * PIXELS_PER_METRE), int((z - lo[1]) * PIXELS_PER_METRE)

    def rect(r: dict, colour, thickness: int = -1) -> None:
        cv2.rectangle(img, px(r["x0"], r["z0"]), px(r["x1"], r["z1"]), colour, thickness)

    if layout:
        for room in layout["apartment"]["rooms"]:
            rect(room, (236, 236, 230))
        for rug, _ in layout["arrangement"]["rugs"]:
            rect(rug, (215, 225, 235))
        for f in layout["arrangement"]["furniture"]:
            rect(f["rect"], (170, 150, 125))
            cv2.putText(img, f["kind"][:5], px(f["rect"]["x0"] + 0.03, f["rect"]["z0"] + 0.15),
                        cv2.FONT_HERSHEY_PLAIN, 0.7, (60, 50, 40), 1, cv2.LINE_AA)  # fmt: skip
        for w in layout["apartment"]["walls"]:
            cv2.line(img, px(w["x0"], w["z0"]), px(w["x1"], w["z1"]), (40, 40, 40), 4)
        for c in layout["arrangement"]["clutter"]:
            cv2.circle(img, px(c["x"], c["z"]), 2, (140, 140, 140), -1)
    for p in np.unique(np.round(xz[ok], 3), axis=0):
        cv2.circle(img, px(*p), 2, (90, 140, 220), -1)
    if path:
        pts = np.array([px(*xz[i]) for i in path if ok[i]], np.int32)
        cv2.polylines(img, [pts], False, (40, 160, 60), 2)
    if layout:
        for o in layout["arrangement"]["objects"]:
            big = o["instance"] == target
            cv2.circle(img, px(o["x"], o["z"]), 6 if big else 3, (220, 30, 30) if big else (200, 120, 20), -1)
    if pose is not None and ok[pose]:
        x, z = xz[pose]
        h = headings[pose]
        tip = px(x + 0.35 * np.cos(h), z + 0.35 * np.sin(h))
        cv2.circle(img, px(x, z), 6, (20, 20, 200), -1)
        cv2.arrowedLine(img, px(x, z), tip, (20, 20, 200), 2, tipLength=0.4)
    return img
