"""A search frame in the manner of the paper's Fig. 3, from its panels' pictures and numbers.

A frame shows the camera image with the top box of every class (red) and the target class's top box (green,
thicker, labelled), a top-down map fitted beside it, and a strip below with the target's product image and
text lines. A panel without its picture says so instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

IMAGE_SIZE = (640, 360)  # width, height of the camera panel
MAP_SIZE = (320, 360)
STRIP_HEIGHT = 200
PRODUCT_SIZE = 180
RED, GREEN, GREY, WHITE, DARK = (220, 40, 40), (40, 200, 60), (150, 150, 150), (255,) * 3, (30,) * 3


def draw_frame(camera: np.ndarray, topdown: np.ndarray, product: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """The RGB uint8 frame: the camera and map panels side by side over a strip with the product and ``lines``.

    Parameters
    ----------
    camera, topdown, product
        The panels of :func:`camera_panel`, :func:`map_panel` and :func:`product_panel`.
    lines
        Text to print beside the product image, one line each.
    """
    top = np.hstack([camera, topdown])
    bottom = np.full((STRIP_HEIGHT, top.shape[1], 3), DARK, np.uint8)
    bottom[10 : 10 + PRODUCT_SIZE, 10 : 10 + PRODUCT_SIZE] = product
    for k, text in enumerate(lines):
        cv2.putText(
            bottom,
            text,
            (PRODUCT_SIZE + 30, 35 + 26 * k),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            WHITE,
            1,
            cv2.LINE_AA,
        )
    return np.vstack([top, bottom])


def camera_panel(rgb: np.ndarray | None, boxes: np.ndarray, row: int, label: str, missing: str = "") -> np.ndarray:
    """The camera panel (:data:`IMAGE_SIZE`): ``rgb`` scaled, every class's top box drawn.

    Parameters
    ----------
    rgb
        The camera image (RGB uint8), or None: a grey panel then says ``no image: <missing>``.
    boxes
        [classes, 4] top box per class (xmin, ymin, xmax, ymax) in ``rgb``'s pixels; xmin < 0 where none.
    row
        The target's class: its box is green, thicker and labelled ``label``.
    label
        The target box's label (its name, or "declared").
    missing
        Why there is no image, for the grey panel.
    """
    if rgb is None:
        panel = np.full((IMAGE_SIZE[1], IMAGE_SIZE[0], 3), GREY, np.uint8)
        centred_text(panel, f"no image: {missing}"[:70])
        return panel
    height, width = rgb.shape[:2]
    shrink = width >= IMAGE_SIZE[0]
    panel = cv2.resize(rgb, IMAGE_SIZE, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_NEAREST)
    # boxes are in the image's pixels: draw them at panel scale, so lines and text stay readable
    boxes = boxes * np.array([IMAGE_SIZE[0] / width, IMAGE_SIZE[1] / height] * 2)
    for cls, box in enumerate(boxes):
        if box[0] >= 0 and cls != row:
            cv2.rectangle(panel, _corner(box[:2]), _corner(box[2:]), RED, 1)
    if boxes[row, 0] >= 0:
        cv2.rectangle(panel, _corner(boxes[row, :2]), _corner(boxes[row, 2:]), GREEN, 3)
        origin = (int(boxes[row, 0]), max(int(boxes[row, 1]) - 6, 16))
        cv2.putText(panel, label, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.6, GREEN, 2, cv2.LINE_AA)
    return panel


def map_panel(drawn: np.ndarray | None) -> np.ndarray:
    """The map panel (:data:`MAP_SIZE`): a top-down map (:func:`avos.drawing.topdown.draw_topdown`) fitted
    into it, its aspect kept; None (no camera pose) gives a panel saying so."""
    panel = np.full((MAP_SIZE[1], MAP_SIZE[0], 3), WHITE, np.uint8)
    if drawn is None:
        centred_text(panel, "no camera pose", DARK)
        return panel
    scale = min(MAP_SIZE[0] / drawn.shape[1], MAP_SIZE[1] / drawn.shape[0])
    size = (max(int(drawn.shape[1] * scale), 1), max(int(drawn.shape[0] * scale), 1))
    y, x = (MAP_SIZE[1] - size[1]) // 2, (MAP_SIZE[0] - size[0]) // 2
    panel[y : y + size[1], x : x + size[0]] = cv2.resize(drawn, size, interpolation=cv2.INTER_AREA)
    return panel


def product_panel(rgb: np.ndarray | None) -> np.ndarray:
    """The product panel (:data:`PRODUCT_SIZE` square): the target's product image (RGB uint8) scaled, or a grey
    panel saying there is none."""
    if rgb is None:
        panel = np.full((PRODUCT_SIZE, PRODUCT_SIZE, 3), GREY, np.uint8)
        centred_text(panel, "no product image", DARK, 0.45)
        return panel
    return cv2.resize(rgb, (PRODUCT_SIZE, PRODUCT_SIZE), interpolation=cv2.INTER_AREA)


def centred_text(panel: np.ndarray, text: str, colour=WHITE, scale: float = 0.5) -> None:
    """Write ``text`` centred in ``panel`` (in place)."""
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    origin = (max((panel.shape[1] - w) // 2, 2), (panel.shape[0] + h) // 2)
    cv2.putText(panel, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def _corner(xy: np.ndarray) -> tuple[int, int]:
    return int(xy[0]), int(xy[1])
