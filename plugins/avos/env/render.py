"""``render()`` frames in the manner of the paper's Fig. 3.

A frame shows the current camera image with the top box of every class (red) and the target class's top box
(green, thicker; labelled when declared), a top-down map of the scan's camera positions with the path so far
and the current pose and heading (red), and the target's product image with the episode's state. The images
come from the world named by the store's ``store.json`` ``"world"``; without it (or when its scan images are
not on disk) the image panels say so and the map and text are still drawn.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from avos import AvosError
from avos.dataset import open_world
from avos.dataset.instances import INSTANCE_NAMES
from avos.drawing.topdown import draw_topdown, read_layout
from avos.env.tables import SearchTables

IMAGE_SIZE = (640, 360)  # width, height of the camera panel
MAP_SIZE = (320, 360)
STRIP_HEIGHT = 200
PRODUCT_SIZE = 180
RED, GREEN, BLUE, GREY, WHITE, DARK = (
    (220, 40, 40),
    (40, 200, 60),
    (60, 110, 230),
    (150, 150, 150),
    (255,) * 3,
    (30,) * 3,
)


class Renderer:
    """Draws frames for one environment's tables; loads the world and its images on first use."""

    def __init__(self, tables: SearchTables):
        self.tables = tables
        self._world = None
        self._world_error: str | None = None

    def world(self):
        """The world the store was built from, or None (with ``_world_error`` saying why)."""
        if self._world is None and self._world_error is None:
            root = self.tables.store_info.get("world")
            if not root:
                self._world_error = "store.json names no world"
            else:
                root = Path(root)
                if not root.is_absolute() and not root.exists():
                    root = Path(self.tables.store_path) / root
                try:
                    self._world = open_world(root)
                except AvosError as exc:
                    self._world_error = str(exc)
        return self._world

    def frame(self, image: int, row: int, visited: list[int], declared: bool, lines: list[str]) -> np.ndarray:
        """An RGB uint8 frame of the pose ``image`` (global index) searching for class ``row``.

        Parameters
        ----------
        image, row
            The current pose and the target's class row.
        visited
            Global images of the episode so far, start first (for the path on the map).
        declared
            The episode ended with a declaration (the target's top box is labelled "declared").
        lines
            Text to print beside the product image.
        """
        top = np.hstack([self._camera(image, row, declared), self._map(image, row, visited)])
        bottom = np.full((STRIP_HEIGHT, top.shape[1], 3), DARK, np.uint8)
        bottom[10 : 10 + PRODUCT_SIZE, 10 : 10 + PRODUCT_SIZE] = self._product(row)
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

    def _camera(self, image: int, row: int, declared: bool) -> np.ndarray:
        rgb = self._scan_image(image)
        if rgb is None:
            panel = np.full((IMAGE_SIZE[1], IMAGE_SIZE[0], 3), GREY, np.uint8)
            _centred_text(panel, f"no image: {self._world_error or 'not on disk'}"[:70])
            return panel
        height, width = rgb.shape[:2]
        shrink = width >= IMAGE_SIZE[0]
        panel = cv2.resize(rgb, IMAGE_SIZE, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_NEAREST)
        # boxes are in the image's pixels: draw them at panel scale, so lines and text stay readable
        boxes = self.tables.top_boxes[image] * np.array([IMAGE_SIZE[0] / width, IMAGE_SIZE[1] / height] * 2)
        for cls, box in enumerate(boxes):
            if box[0] >= 0 and cls != row:
                cv2.rectangle(panel, _corner(box[:2]), _corner(box[2:]), RED, 1)
        if boxes[row, 0] >= 0:
            cv2.rectangle(panel, _corner(boxes[row, :2]), _corner(boxes[row, 2:]), GREEN, 3)
            label = "declared" if declared else INSTANCE_NAMES[row]
            origin = (int(boxes[row, 0]), max(int(boxes[row, 1]) - 6, 16))
            cv2.putText(panel, label, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.6, GREEN, 2, cv2.LINE_AA)
        return panel

    def _scan_image(self, image: int) -> np.ndarray | None:
        world = self.world()
        if world is None:
            return None
        t = self.tables
        scan = t.scans[t.scan_of[image]]
        try:
            return world.scan(scan).rgb(world.scan(scan).image_index(t.image_name(image)))
        except AvosError as exc:
            self._world_error = str(exc)
            return None

    def _map(self, image: int, row: int, visited: list[int]) -> np.ndarray:
        t = self.tables
        scan = int(t.scan_of[image])
        lo, hi = int(t.offsets[scan]), int(t.offsets[scan + 1])
        if not np.isfinite(t.positions[image]).all():
            panel = np.full((MAP_SIZE[1], MAP_SIZE[0], 3), WHITE, np.uint8)
            _centred_text(panel, "no camera pose", DARK)
            return panel
        world = self.world()
        layout = read_layout(world.root / t.scans[scan]) if world is not None else None
        local = [i - lo for i in visited]
        drawn = draw_topdown(t.positions[lo:hi], t.headings[lo:hi], layout, image - lo, row + 1, local)
        # fit the map into the panel, keeping its aspect
        scale = min(MAP_SIZE[0] / drawn.shape[1], MAP_SIZE[1] / drawn.shape[0])
        size = (max(int(drawn.shape[1] * scale), 1), max(int(drawn.shape[0] * scale), 1))
        panel = np.full((MAP_SIZE[1], MAP_SIZE[0], 3), WHITE, np.uint8)
        y, x = (MAP_SIZE[1] - size[1]) // 2, (MAP_SIZE[0] - size[0]) // 2
        panel[y : y + size[1], x : x + size[0]] = cv2.resize(drawn, size, interpolation=cv2.INTER_AREA)
        return panel

    def _product(self, row: int) -> np.ndarray:
        world = self.world()
        files = world.products.get(INSTANCE_NAMES[row], []) if world is not None else []
        bgr = cv2.imread(str(files[0]), cv2.IMREAD_COLOR) if files else None
        if bgr is None:
            panel = np.full((PRODUCT_SIZE, PRODUCT_SIZE, 3), GREY, np.uint8)
            _centred_text(panel, "no product image", DARK, 0.45)
            return panel
        return cv2.resize(
            cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (PRODUCT_SIZE, PRODUCT_SIZE), interpolation=cv2.INTER_AREA
        )


def _corner(xy: np.ndarray) -> tuple[int, int]:
    return int(xy[0]), int(xy[1])


def _centred_text(panel: np.ndarray, text: str, colour=WHITE, scale: float = 0.5) -> None:
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    origin = (max((panel.shape[1] - w) // 2, 2), (panel.shape[0] + h) // 2)
    cv2.putText(panel, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
