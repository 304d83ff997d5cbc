"""Top-down maps: whole furniture names that fit their rectangles, and a legend of the marks drawn."""

import cv2
import numpy as np
from avos.drawing.topdown import (
    FONT,
    LABEL_SCALE,
    MAP_PIXELS_PER_METRE,
    MARGIN,
    draw_topdown,
    legend_image,
    read_layout,
    scan_map,
)

SCALE = 100  # pixels per metre
LAYOUT = {
    "apartment": {"bounds": {"x0": 0.0, "z0": 0.0, "x1": 4.0, "z1": 3.0}, "rooms": [], "walls": []},
    "arrangement": {"rugs": [], "clutter": [], "objects": [], "furniture": [
        {"kind": "coffee_table", "rect": {"x0": 0.5, "z0": 0.5, "x1": 2.5, "z1": 1.0}},  # wide: a name across
        {"kind": "wardrobe", "rect": {"x0": 3.2, "z0": 0.5, "x1": 3.6, "z1": 2.5}},  # tall and narrow: upright
    ]},
}  # fmt: skip
XZ, HEADINGS = np.array([[1.0, 2.0], [2.0, 2.0]]), np.zeros(2)


def ink(img: np.ndarray, x0: float, z0: float, x1: float, z1: float) -> tuple[int, int]:
    """The width and height of the dark (text) pixels inside a rectangle given in metres."""
    c0, r0, c1, r1 = (int((v + MARGIN) * SCALE) for v in (x0, z0, x1, z1))
    dark = (img[r0:r1, c0:c1] < 100).all(axis=2)
    rows, cols = np.where(dark.any(axis=1))[0], np.where(dark.any(axis=0))[0]
    return int(np.ptp(cols)) + 1, int(np.ptp(rows)) + 1


def text_width(text: str) -> int:
    return cv2.getTextSize(text, FONT, LABEL_SCALE, 1)[0][0]


def test_furniture_names_are_whole_and_fit_their_rectangles():
    img = draw_topdown(XZ, HEADINGS, LAYOUT, pixels_per_metre=SCALE)
    wide, high = ink(img, 0.5, 0.5, 2.5, 1.0)
    assert wide >= 0.9 * text_width("coffee table") and high < 20  # the whole name, across
    wide, high = ink(img, 3.2, 0.5, 3.6, 2.5)
    assert high >= 0.9 * text_width("wardrobe") and wide < 20  # upright in the narrow wardrobe


def test_legend_explains_the_marks_drawn():
    plain = draw_topdown(XZ, HEADINGS, LAYOUT, pose=0, path=[0, 1], pixels_per_metre=SCALE)
    keyed = draw_topdown(XZ, HEADINGS, LAYOUT, pose=0, path=[0, 1], legend=True, pixels_per_metre=SCALE)
    key = legend_image(["furniture", "camera", "path", "pose"], plain.shape[0])
    assert keyed.shape == (plain.shape[0], plain.shape[1] + key.shape[1], 3)
    assert np.array_equal(keyed[:, : plain.shape[1]], plain) and np.array_equal(keyed[:, plain.shape[1] :], key)
    assert legend_image(["wall"]).shape[0] < legend_image(["wall", "rug", "object"]).shape[0]


def test_scan_map_is_the_scan_in_metres_with_its_layout_and_a_legend(tiny_world):
    scan = tiny_world.scan(tiny_world.scan_names[0])
    img = scan_map(scan)
    xz = scan.positions[:, [0, 2]] / 1000.0  # millimetres on disk
    plain = draw_topdown(xz, scan.headings, read_layout(scan.path), pixels_per_metre=MAP_PIXELS_PER_METRE)
    assert img.shape[1] > plain.shape[1] and np.array_equal(img[: plain.shape[0], : plain.shape[1]], plain)
