"""render() with the scan's images on disk: camera panel, map and product image (the paper's Fig. 3)."""

import cv2
import numpy as np
from avos.dataset import write_instance_id_map, write_scan_metadata
from avos.dataset.instances import INSTANCE_NAMES, depth_name
from avos.env import SearchEnv, load_tables
from avos.env.synthetic import synthetic_scan_features
from avos.store import ARRAY_DTYPES, write_scan_features, write_store_info

SCAN = "Home_001_1"
CAMERA_COLOUR = (0, 0, 250)  # BGR: every scan image is pure red
PRODUCT_COLOUR = (250, 0, 0)  # BGR: the product images are pure blue


def make_world_and_store(root):
    features = synthetic_scan_features(SCAN, side=2, dim=8, rng=np.random.default_rng(3))
    world = root / "world"
    scan_dir = world / SCAN
    (scan_dir / "jpg_rgb").mkdir(parents=True)
    (scan_dir / "high_res_depth").mkdir()
    for name in features.image_names:
        cv2.imwrite(str(scan_dir / "jpg_rgb" / name), np.full((108, 192, 3), CAMERA_COLOUR, np.uint8))
        cv2.imwrite(str(scan_dir / "high_res_depth" / depth_name(name)), np.full((108, 192), 1500, np.uint16))
    n = features.num_images
    positions = np.column_stack([features.positions[:, 0], np.ones(n), features.positions[:, 1]]) * 1000
    directions = np.column_stack([np.cos(features.headings), np.zeros(n), np.sin(features.headings)])
    write_scan_metadata(
        scan_dir,
        image_names=features.image_names,
        moves=features.moves,
        boxes=[np.zeros((0, 6), np.int32)] * n,
        world_pos_mm=positions,
        directions=directions,
        intrinsics=(192, 108, 100.0, 100.0, 96.0, 54.0),
        present_names=[],
    )
    write_instance_id_map(world)
    products = world / "products"
    for name in INSTANCE_NAMES:
        (products / name).mkdir(parents=True)
        cv2.imwrite(str(products / name / "0.png"), np.full((64, 64, 3), PRODUCT_COLOUR, np.uint8))
    store = root / "store"
    arrays = {name: getattr(features, name) for name in ARRAY_DTYPES}
    write_scan_features(store / SCAN, SCAN, features.image_names, arrays, {"proposals": "gt"})
    write_store_info(store, {"proposals": "gt", "world": str(world), "splits": {"train": {SCAN: ""}}})
    return store


def test_frame_shows_the_scan_image_and_the_product_image(tmp_path):
    env = SearchEnv(load_tables(make_world_and_store(tmp_path)), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    blue = (frame[..., 2] > 200) & (frame[..., 0] < 60) & (frame[..., 1] < 60)
    assert red[:360, :640].mean() > 0.5  # the camera panel holds the scan image (boxes drawn over it)
    assert blue[360:].sum() > 150 * 150  # the target's product image in the bottom strip
    env.step(6)
    assert not np.array_equal(env.render(), frame)  # the heading arrow turned


def test_frame_without_the_scan_images_is_a_plain_panel(tmp_path):
    store = make_world_and_store(tmp_path)
    for image in (tmp_path / "world" / SCAN / "jpg_rgb").iterdir():
        image.unlink()
    env = SearchEnv(load_tables(store), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    assert frame.shape == (560, 960, 3) and red[:360, :640].mean() < 0.01
