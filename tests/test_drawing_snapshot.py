"""The Fig. 3 frame from its panels: sizes, boxes at panel scale, the map fitted, panels that say what is missing."""

import numpy as np
from avos.drawing.snapshot import (
    GREEN,
    GREY,
    IMAGE_SIZE,
    MAP_SIZE,
    PRODUCT_SIZE,
    RED,
    STRIP_HEIGHT,
    camera_panel,
    draw_frame,
    map_panel,
    product_panel,
)


def test_the_frame_puts_camera_and_map_side_by_side_over_the_strip():
    camera = camera_panel(None, np.full((3, 4), -1.0), 0, "target", "no world")
    frame = draw_frame(camera, map_panel(None), product_panel(None), ["a line"])
    assert frame.shape == (IMAGE_SIZE[1] + STRIP_HEIGHT, IMAGE_SIZE[0] + MAP_SIZE[0], 3)
    assert (frame[:10, :10] == GREY).all()  # the camera panel without an image is grey
    assert (frame[IMAGE_SIZE[1] + 10, 10 : 10 + PRODUCT_SIZE] == GREY).all()  # and so is the missing product


def test_boxes_are_drawn_at_panel_scale_the_target_green_and_absent_ones_not_at_all():
    rgb = np.zeros((180, 320, 3), np.uint8)  # half the panel's size: boxes scale by 2
    boxes = np.array([[10, 10, 50, 50], [-1, -1, -1, -1], [100, 100, 150, 150]], float)
    panel = camera_panel(rgb, boxes, row=2, label="mug")
    assert panel.shape == (IMAGE_SIZE[1], IMAGE_SIZE[0], 3)
    assert (panel[20, 20:100] == RED).all()  # class 0's top edge, at twice its pixels
    assert (panel[200, 220:280] == GREEN).all()  # the target's, thicker
    assert not (panel[:15] != 0).any()  # nothing above the boxes (the label sits at the target box)


def test_the_map_keeps_its_aspect_and_is_centred():
    drawn = np.zeros((50, 200, 3), np.uint8)  # 4:1 in a 320×360 panel: 320×80, centred vertically
    panel = map_panel(drawn)
    dark = (panel == 0).all(axis=2)
    rows, cols = np.flatnonzero(dark.any(1)), np.flatnonzero(dark.any(0))
    assert (cols[0], cols[-1], rows[0], rows[-1]) == (0, 319, 140, 219)
