"""``render()`` frames in the manner of the paper's Fig. 3: what each panel shows, from the tables and the world;
:mod:`avos.drawing.snapshot` and :mod:`avos.drawing.topdown` draw it.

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
from avos.drawing.snapshot import camera_panel, draw_frame, map_panel, product_panel
from avos.drawing.topdown import draw_topdown, read_layout
from avos.env.tables import SearchTables


class Renderer:
    """Draws frames for one environment's tables; loads the world and its images on first use."""

    def __init__(self, tables: SearchTables):
        self.tables = tables
        self._world = None
        self._world_error: str | None = None

    def world(self):
        """The world the store was built from, or None (with ``_world_error`` saying why)."""
        if self._world is None and self._world_error is None:
            root = self.tables.info.get("world")
            if not root:
                self._world_error = "store.json names no world"
            else:
                root = Path(root)
                if not root.is_absolute() and not root.exists():
                    root = Path(self.tables.path) / root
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
        rgb = self._scan_image(image)
        label = "declared" if declared else INSTANCE_NAMES[row]
        camera = camera_panel(rgb, self.tables.top_boxes[image], row, label, self._world_error or "not on disk")
        return draw_frame(camera, self._map(image, row, visited), product_panel(self._product(row)), lines)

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
        if not np.isfinite(t.positions[image]).all():
            return map_panel(None)
        scan = int(t.scan_of[image])
        lo, hi = int(t.offsets[scan]), int(t.offsets[scan + 1])
        world = self.world()
        layout = read_layout(world.root / t.scans[scan]) if world is not None else None
        local = [i - lo for i in visited]
        return map_panel(draw_topdown(t.positions[lo:hi], t.headings[lo:hi], layout, image - lo, row + 1, local))

    def _product(self, row: int) -> np.ndarray | None:
        """The target's first product image (RGB), or None without one."""
        world = self.world()
        files = world.products.get(INSTANCE_NAMES[row], []) if world is not None else []
        bgr = cv2.imread(str(files[0]), cv2.IMREAD_COLOR) if files else None
        return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
