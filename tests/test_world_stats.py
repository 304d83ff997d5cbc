"""avos world-stats as a library stage: the files it writes, the views it samples, a failed PNG encode."""

import json

import cv2
import numpy as np
import pytest
from avos import AvosError
from avos.dataset import world_stats
from avos.dataset.world_stats import sample_views, write_png, write_world_stats
from avos.drawing.topdown import scan_map


def test_world_stats_writes_the_figures_a_map_per_scan_and_a_contact_sheet(tiny_world, tmp_path):
    stats = write_world_stats(tiny_world, tmp_path, tasks=20, seed=0)
    assert json.loads((tmp_path / "stats.json").read_text()) == stats
    assert [r["scan"] for r in stats["scans"]] == list(tiny_world.scan_names)
    name = tiny_world.scan_names[0]
    drawn = cv2.imdecode(np.frombuffer((tmp_path / f"map_{name}.png").read_bytes(), np.uint8), cv2.IMREAD_COLOR)
    assert np.array_equal(drawn[..., ::-1], scan_map(tiny_world.scan(name)))  # lossless, RGB kept
    assert cv2.imread(str(tmp_path / "contact_sheet.png")) is not None


def test_sample_views_are_seeded_and_prefer_views_with_boxes(tiny_world):
    views = list(sample_views(tiny_world, per_scan=2, seed=3))
    assert [name for name, _, _ in views] == [s for s in tiny_world.scan_names for _ in range(2)]
    assert all(len(boxes) for _, _, boxes in views)  # every tiny scan has at least two views with boxes
    again = list(sample_views(tiny_world, per_scan=2, seed=3))
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(views, again, strict=True))


def test_a_picture_that_cannot_be_encoded_is_an_error_and_no_file(tmp_path, monkeypatch):
    monkeypatch.setattr(world_stats.cv2, "imencode", lambda ext, img: (False, None))
    with pytest.raises(AvosError, match="could not encode"):
        write_png(tmp_path / "map.png", np.zeros((4, 4, 3), np.uint8))
    assert not list(tmp_path.iterdir())
