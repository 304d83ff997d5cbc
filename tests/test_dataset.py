"""avos.dataset: writer → reader round trip, byte-identical writes, real-AVD quirks and worlds."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import scipy.io
from avos import AvosError
from avos.dataset import (
    DEFAULT_INTRINSICS,
    MOVE_NAMES,
    load_scan,
    open_world,
    write_instance_id_map,
    write_scan_metadata,
)
from avos.dataset.instances import PAPER_SPLITS, depth_name, image_name
from avos.dataset.writer import IMAGE_STRUCT_FIELDS

W, H = 32, 18
INTRINSICS = (W, H, 17.5, 17.5, 15.5, 8.5)
SPACING_MM = 400.0
CAMERA_HEIGHT_MM = 1000.0
F, B, L, R, CCW, CW = range(6)


def scan_inputs(positions: int = 3, home: int = 1, scan: int = 1, isolated: int = 1) -> dict:
    """A hand-made scan: ``positions`` poses on a line along x, 12 headings each (heading h = h·30°).

    Forward/backward move along the line at headings 0 and 6 (facing +x / -x), left/right at 3 and 9;
    the last ``isolated`` positions have rotations only (a real-AVD quirk).
    """
    n = positions * 12
    names = [image_name(0, home, scan, i + 1) + ".jpg" for i in range(n)]
    moves = np.full((n, 6), -1, dtype=np.int64)
    joined = positions - isolated
    for p in range(positions):
        for h in range(12):
            i = p * 12 + h
            moves[i, CW], moves[i, CCW] = p * 12 + (h + 1) % 12, p * 12 + (h - 1) % 12
            ahead, behind = (p + 1) * 12 + h, (p - 1) * 12 + h
            has_ahead, has_behind = p + 1 < joined, 0 < p < joined
            # Facing +x forward is ahead; facing +z (h = 3) the camera's right is -x (world y up).
            for heading, towards_ahead, away in ((0, F, B), (6, B, F), (3, L, R), (9, R, L)):
                if h == heading and p < joined:
                    moves[i, towards_ahead] = ahead if has_ahead else -1
                    moves[i, away] = behind if has_behind else -1
    angle = np.tile(np.arange(12) * np.pi / 6, positions)
    directions = np.stack([np.cos(angle), np.zeros(n), np.sin(angle)], axis=1)
    world_pos = np.stack(
        [np.repeat(np.arange(positions) * SPACING_MM, 12), np.full(n, CAMERA_HEIGHT_MM), np.zeros(n)], axis=1
    )
    boxes = [np.zeros((0, 6), dtype=np.int64) for _ in range(n)]
    boxes[0] = np.array([[2, 3, 20, 15, 23, 3], [0, 0, W, H, 5, 1]])  # softsoap_gold, coca_cola_glass_bottle
    boxes[13] = np.array([[4, 4, 9, 8, 14, 5]])  # mahatma_rice
    return dict(
        image_names=names,
        moves=moves,
        boxes=boxes,
        world_pos_mm=world_pos,
        directions=directions,
        intrinsics=INTRINSICS,
        present_names=["softsoap_gold", "coca_cola_glass_bottle", "mahatma_rice"],
    )


def write_images(scan_dir: Path, names: list[str]) -> None:
    """Tiny JPEGs (colour = index) and 16-bit depth PNGs (mm; the top-left pixel has no reading)."""
    (scan_dir / "jpg_rgb").mkdir(parents=True, exist_ok=True)
    (scan_dir / "high_res_depth").mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        bgr = np.zeros((H, W, 3), dtype=np.uint8)
        bgr[..., 2] = 200  # red in RGB
        bgr[..., 1] = 5 * (i % 40)
        cv2.imwrite(str(scan_dir / "jpg_rgb" / name), bgr)
        depth = np.full((H, W), 1500 + i, dtype=np.uint16)
        depth[0, 0] = 0
        cv2.imwrite(str(scan_dir / "high_res_depth" / depth_name(name)), depth)


def make_scan(root: Path, name: str = "Home_001_1", **kwargs) -> tuple[Path, dict]:
    """Write a complete small scan ``root/name`` and return its folder and writer inputs."""
    home, scan = int(name.split("_")[1]), int(name.split("_")[2])
    inputs = scan_inputs(home=home, scan=scan, **kwargs)
    scan_dir = root / name
    write_scan_metadata(scan_dir, **inputs)
    write_images(scan_dir, inputs["image_names"])
    return scan_dir, inputs


def load_quietly(scan_dir: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_scan(scan_dir)


def test_round_trip(tmp_path):
    scan_dir, inputs = make_scan(tmp_path)
    scan = load_quietly(scan_dir)
    n = len(inputs["image_names"])
    assert len(scan) == n and scan.image_names == inputs["image_names"]
    assert scan.name == "Home_001_1" and scan.scene_type == "Home"
    np.testing.assert_array_equal(scan.moves, inputs["moves"])
    assert scan.moves.shape == (n, 6) and MOVE_NAMES[5] == "rotate_cw"
    np.testing.assert_allclose(scan.positions, inputs["world_pos_mm"], atol=1e-9)
    np.testing.assert_allclose(scan.headings[:12], np.angle(np.exp(1j * np.arange(12) * np.pi / 6)), atol=1e-12)
    for got, want in zip(scan.boxes, inputs["boxes"], strict=True):
        np.testing.assert_array_equal(got, want.reshape(-1, 6))
    assert scan.intrinsics == INTRINSICS
    assert scan.present_names == ("softsoap_gold", "coca_cola_glass_bottle", "mahatma_rice")
    assert scan.present_ids == (23, 5, 14)
    assert scan.scale == 1000.0
    # Look-alike groups: a softsoap_gold box counts for softsoap_white (24), not for advil (1).
    assert scan.in_view(0, 24) and scan.in_view(0, 5) and not scan.in_view(0, 1) and not scan.in_view(1, 24)
    assert scan.has_box[13, 14] and scan.has_box.sum() == 3
    assert scan.image_index("000110000020101.jpg") == 1 and scan.image_index("000110000020101") == 1
    with pytest.raises(AvosError, match="no image"):
        scan.image_index("000110099990101.jpg")
    depth = scan.depth(7)
    assert depth.dtype == np.float32 and depth.shape == (H, W)
    assert depth[0, 0] == 0 and depth[5, 5] == pytest.approx(1.507)
    rgb = scan.rgb(2)
    assert rgb.dtype == np.uint8 and rgb.shape == (H, W, 3)
    assert abs(int(rgb[9, 16, 0]) - 200) < 8 and abs(int(rgb[9, 16, 1]) - 10) < 8 and rgb[9, 16, 2] < 8


def test_camera_poses_project_like_a_camera(tmp_path):
    scan_dir, _ = make_scan(tmp_path)
    scan = load_scan(scan_dir)
    fx, fy, cx, cy = scan.intrinsics[2:]
    for i in range(len(scan)):
        R, t = scan.rotations[i], scan.translations[i]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ scan.positions[i] + t, 0, atol=1e-9)  # the centre is the origin
        # A point 2 m ahead projects to the principal point; a point above it to a smaller row.
        ahead = scan.positions[i] + 2000 * scan.directions[i]
        for point, above in ((ahead, False), (ahead + [0, 300, 0], True)):
            x, y, z = R @ point + t
            assert z == pytest.approx(2000)
            assert fx * x / z + cx == pytest.approx(cx)
            assert (fy * y / z + cy < cy - 1) if above else (fy * y / z + cy == pytest.approx(cy))
    # Facing +z (heading 3), world -x is on the camera's right (image x grows): the 'right' move's side.
    R, t = scan.rotations[15], scan.translations[15]
    assert (R @ (scan.positions[15] + [-300, 0, 2000]) + t)[0] > 0


def test_rotating_clockwise_turns_right(tmp_path):
    """rotate_cw goes to the next heading (+30°), which the camera sees on its right."""
    scan_dir, _ = make_scan(tmp_path)
    scan = load_scan(scan_dir)
    for i in range(len(scan)):
        j = scan.moves[i, CW]
        R, t = scan.rotations[i], scan.translations[i]
        x, _, z = R @ (scan.positions[i] + 1000 * scan.directions[j]) + t
        assert x > 0 and z > 0


def test_image_structs_follow_spec(tmp_path):
    scan_dir, inputs = make_scan(tmp_path)
    mat = scipy.io.loadmat(scan_dir / "image_structs.mat")
    structs = mat["image_structs"]
    assert structs.shape == (1, 36) and structs.dtype.names == IMAGE_STRUCT_FIELDS
    scale = mat["scale"][0][0]
    first = structs[0][0]
    assert first["image_name"][0] == "000110000010101.jpg"
    assert first["R"].shape == (3, 3) and first["t"].shape == (3, 1) and first["quat"].shape == (4, 1)
    np.testing.assert_allclose(first["world_pos"][:, 0] * scale, inputs["world_pos_mm"][0])
    np.testing.assert_allclose(first["scaled_world_pos"], first["world_pos"] * scale)
    assert first["rotate_cw"][0] == "000110000020101.jpg"
    assert first["translate_forward"][0] == "000110000130101.jpg" and first["translate_backward"].size == 0
    assert first["image_id"][0][0] == 1 and first["camera_id"][0][0] == 1
    # One cluster per position: images joined by rotations.
    clusters = [int(s["cluster_id"][0][0]) for s in structs[0]]
    assert clusters == [p + 1 for p in range(3) for _ in range(12)]
    # quat is R as [w, x, y, z].
    w, x, y, z = first["quat"][:, 0]
    quat_r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    np.testing.assert_allclose(quat_r, first["R"], atol=1e-12)
    annotations = json.loads((scan_dir / "annotations.json").read_text())
    entry = annotations["000110000010101.jpg"]
    assert sorted(entry) == sorted(["bounding_boxes", *MOVE_NAMES])
    assert entry["backward"] == "" and entry["bounding_boxes"][0] == [2, 3, 20, 15, 23, 3]
    lines = (scan_dir / "cameras.txt").read_text().splitlines()
    assert lines[-1].split()[:4] == ["1", "OPENCV", "32", "18"] and len(lines[-1].split()) == 12


def test_writes_are_byte_identical(tmp_path):
    inputs = scan_inputs()
    write_scan_metadata(tmp_path / "a" / "Home_001_1", **inputs)
    write_scan_metadata(tmp_path / "b" / "Home_001_1", **inputs, scale=1000.0)
    files = sorted(p.name for p in (tmp_path / "a" / "Home_001_1").iterdir())
    assert files == ["annotations.json", "cameras.txt", "image_structs.mat", "present_instance_names.txt"]
    for name in files:
        assert (tmp_path / "a" / "Home_001_1" / name).read_bytes() == (
            tmp_path / "b" / "Home_001_1" / name
        ).read_bytes()
    header = (tmp_path / "a" / "Home_001_1" / "image_structs.mat").read_bytes()[:116]
    assert header.startswith(b"MATLAB 5.0 MAT-file") and b"Created on" not in header
    write_instance_id_map(tmp_path / "a")
    write_instance_id_map(tmp_path / "b")
    text = (tmp_path / "a" / "instance_id_map.txt").read_text()
    assert text == (tmp_path / "b" / "instance_id_map.txt").read_text()
    lines = text.splitlines()
    assert lines[0] == "background 0" and lines[1] == "advil_liqui_gels 1" and lines[-1] == "red_cup 33"


def test_writer_scale_keeps_millimetres(tmp_path):
    scan_dir = tmp_path / "Home_001_1"
    inputs = scan_inputs()
    write_scan_metadata(scan_dir, **inputs, scale=37.5)
    write_images(scan_dir, inputs["image_names"])
    scan = load_scan(scan_dir)
    assert scan.scale == 37.5
    np.testing.assert_allclose(scan.positions, inputs["world_pos_mm"], atol=1e-9)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", scan.rotations, scan.positions) + scan.translations, 0, atol=1e-9
    )


def _edit_annotations(scan_dir: Path, edit) -> None:
    file = scan_dir / "annotations.json"
    annotations = json.loads(file.read_text())
    edit(annotations)
    file.write_text(json.dumps(annotations))


def _set(image: str, key: str, value):
    def edit(annotations):
        annotations[image][key] = value

    return edit


IMG0, IMG5, IMG13 = "000110000010101.jpg", "000110000060101.jpg", "000110000140101.jpg"


@pytest.mark.parametrize(
    ("breakage", "match"),
    [
        (
            lambda d: _edit_annotations(d, _set(IMG13, "forward", "000110009990101.jpg")),
            "annotations.json: image 000110000140101.jpg has a dangling 'forward' pointer",
        ),
        (
            lambda d: (d / "jpg_rgb" / IMG5).unlink(),
            r"jpg_rgb/000110000060101\.jpg \(image 000110000060101\.jpg\)",
        ),
        (
            lambda d: (d / "high_res_depth" / "000110000060103.png").unlink(),
            r"high_res_depth/000110000060103\.png \(image 000110000060101\.jpg\) is missing",
        ),
        (
            lambda d: (d / "annotations.json").write_text((d / "annotations.json").read_text()[:500]),
            "annotations.json is truncated or malformed",
        ),
        (
            lambda d: (d / "annotations.json").write_text("[1, 2]"),
            "annotations.json must be a non-empty object",
        ),
        (
            lambda d: _edit_annotations(d, lambda a: a[IMG5].pop("rotate_ccw")),
            "image 000110000060101.jpg has no 'rotate_ccw' entry",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, 2, 3, 4, 5]])),
            "image 000110000060101.jpg has malformed bounding_boxes",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, 2, 3.5, 4, 5, 1]])),
            "image 000110000060101.jpg has malformed bounding_boxes",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[9, 2, 9, 4, 5, 1]])),
            r"image 000110000060101.jpg has a malformed box \[9, 2, 9, 4, 5, 1\]",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, 2, W + 1, 4, 5, 1]])),
            r"image 000110000060101.jpg has a malformed box \[1, 2, 33, 4, 5, 1\]",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, -1, 8, 4, 5, 1]])),
            "image 000110000060101.jpg has a malformed box",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, 2, 8, 4, 34, 1]])),
            r"image 000110000060101.jpg has a malformed box \[1, 2, 8, 4, 34, 1\]",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "bounding_boxes", [[1, 2, 8, 4, 0, 1]])),
            "image 000110000060101.jpg has a malformed box",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG5, "rotate_cw", "000110000010101.jpg")),
            "following 'rotate_cw' from image 000110000010101.jpg returns to it after 6 steps",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG13, "rotate_cw", IMG13)),
            "from image 000110000140101.jpg returns to it after 1 steps",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG13, "rotate_cw", IMG0)),
            "from image 000110000130101.jpg returns to it not after 12 steps",
        ),
        (
            lambda d: _edit_annotations(d, _set(IMG13, "rotate_cw", "")),
            "image 000110000140101.jpg has no 'rotate_cw'",
        ),
        (lambda d: (d / "image_structs.mat").unlink(), "image_structs.mat is missing"),
        (lambda d: (d / "image_structs.mat").write_bytes(b"junk" * 100), "image_structs.mat is not an AVD"),
        (
            lambda d: (d / "present_instance_names.txt").write_text("red_cup\nblue_cup\n"),
            r"unknown instances \['blue",
        ),
        (
            lambda d: (d / "cameras.txt").write_text("1 FISHEYE 32 18 1 2\n"),
            "cameras.txt line 1 is not a COLMAP",
        ),
    ],
)
def test_validation_errors(tmp_path, breakage, match):
    scan_dir, _ = make_scan(tmp_path)
    breakage(scan_dir)
    with pytest.raises(AvosError, match=match) as info:
        load_scan(scan_dir)
    assert "\n" not in str(info.value)


def test_image_names_must_match_folder(tmp_path):
    scan_dir, _ = make_scan(tmp_path)
    moved = scan_dir.rename(tmp_path / "Home_002_1")
    with pytest.raises(
        AvosError, match="image 000110000010101.jpg belongs to scan Home_001_1, not to folder Home_002_1"
    ):
        load_scan(moved)
    _edit_annotations(tmp_path / "Home_002_1", lambda a: a.update({"12345.jpg": a[IMG0]}))
    with pytest.raises(AvosError, match="'12345.jpg' is not an AVD name"):
        load_scan(moved)


def test_real_avd_quirks_are_tolerated(tmp_path):
    # Unregistered images: empty R/t in image_structs.mat, as in some real AVD scans.
    scan_dir, inputs = make_scan(tmp_path, isolated=1)
    file = scan_dir / "image_structs.mat"
    mat = scipy.io.loadmat(file)
    structs = mat["image_structs"]
    for i in (4, 30):
        structs[0, i]["R"] = np.zeros((0, 0))
        structs[0, i]["t"] = np.zeros((0, 0))
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, {"image_structs": structs, "scale": mat["scale"]})
    file.write_bytes(buffer.getvalue())
    (scan_dir / "cameras.txt").unlink()  # optional in AVD
    scan = load_quietly(scan_dir)
    assert np.isnan(scan.positions[[4, 30]]).all() and np.isnan(scan.headings[[4, 30]]).all()
    known = np.ones(len(scan), dtype=bool)
    known[[4, 30]] = False
    np.testing.assert_allclose(scan.positions[known], inputs["world_pos_mm"][known])
    # The isolated last position has only rotations.
    assert (scan.moves[24:, :4] == -1).all() and (scan.moves[24:, 4:] >= 0).all()
    # Without cameras.txt: AVD's typical camera scaled to the image size.
    assert scan.intrinsics == DEFAULT_INTRINSICS.scaled_to(W, H)
    assert scan.intrinsics.fx == pytest.approx(1070.0 * W / 1920)


def test_writer_marks_unregistered_images(tmp_path):
    inputs = scan_inputs()
    inputs["world_pos_mm"][7] = np.nan
    scan_dir = tmp_path / "Home_001_1"
    write_scan_metadata(scan_dir, **inputs)
    write_images(scan_dir, inputs["image_names"])
    assert scipy.io.loadmat(scan_dir / "image_structs.mat")["image_structs"][0, 7]["R"].size == 0
    scan = load_quietly(scan_dir)
    assert np.isnan(scan.positions[7]).all() and np.isfinite(scan.positions[8]).all()


def test_writer_refuses_inconsistent_inputs(tmp_path):
    inputs = scan_inputs()
    inputs["moves"] = inputs["moves"][:-1]
    with pytest.raises(ValueError, match="moves must be"):
        write_scan_metadata(tmp_path / "Home_001_1", **inputs)
    inputs = scan_inputs()
    inputs["boxes"][3] = np.array([1, 2, 3, 4, 5, 6])
    with pytest.raises(ValueError, match="boxes must be"):
        write_scan_metadata(tmp_path / "Home_001_1", **inputs)


def test_open_world_with_splits_and_products(tmp_path):
    write_instance_id_map(tmp_path)
    make_scan(tmp_path, "Home_001_1")
    make_scan(tmp_path, "Home_001_2")
    make_scan(tmp_path, "Home_002_1")
    (tmp_path / "Home_003_1").mkdir()  # no annotations.json: not a scan
    (tmp_path / ".Home_004_1.x.tmp").mkdir()  # an interrupted atomic write
    splits = {
        "train": {"Home_001_1": "medium", "Home_002_1": "hard"},
        "test_arrangement": {"Home_001_2": "medium"},
        "test_apartment": {},
    }
    (tmp_path / "splits.json").write_text(json.dumps(splits))
    for view in ("a.png", "b.png"):
        (tmp_path / "products" / "red_cup").mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(tmp_path / "products" / "red_cup" / view), np.zeros((4, 4, 3), np.uint8))
    world = open_world(tmp_path)
    assert world.scan_names == ("Home_001_1", "Home_001_2", "Home_002_1")
    assert world.instance_ids["background"] == 0 and world.instance_ids["red_cup"] == 33
    assert world.splits == {**splits, "validation": {}}  # a world made before validation scans: none
    assert world.split("train") == ["Home_001_1", "Home_002_1"] and world.split("test_apartment") == []
    assert world.difficulty("Home_001_2") == "medium" and world.difficulty("Home_009_1") == ""
    assert [p.name for p in world.products["red_cup"]] == ["a.png", "b.png"] and list(world.products) == ["red_cup"]
    scan = world.scan("Home_001_2")
    assert scan.name == "Home_001_2" and world.scan("Home_001_2") is scan
    assert scan.image_names[0] == "000120000010101.jpg"
    with pytest.raises(AvosError, match="has no scan 'Home_003_1'"):
        world.scan("Home_003_1")
    assert world.split("validation") == []
    with pytest.raises(AvosError, match="unknown split"):
        world.split("val")


def test_world_without_splits_uses_paper_splits(tmp_path):
    write_instance_id_map(tmp_path)
    make_scan(tmp_path, "Home_005_2")
    world = open_world(tmp_path)
    assert world.splits == PAPER_SPLITS and world.products == {}
    assert world.split("test_arrangement") == ["Home_005_2"] and world.difficulty("Home_005_2") == "simple"


@pytest.mark.parametrize(
    ("splits", "match"),
    [
        ("{", "splits.json is malformed JSON"),
        (json.dumps({"train": {}}), r"the keys train, test_arrangement, test_apartment \(and optionally validation\)"),
        (
            json.dumps(
                {
                    "train": {"Home_001_1": "hard"},
                    "validation": {"Home_001_1": "hard"},
                    "test_arrangement": {},
                    "test_apartment": {},
                }
            ),  # fmt: skip
            r"splits.json: scan Home_001_1 is in both the train and the validation split; a scan belongs to one",
        ),
        (
            json.dumps({"train": {"Home_001_1": "easy"}, "test_arrangement": {}, "test_apartment": {}}),
            "train.Home_001_1 has difficulty 'easy'",
        ),
        (
            json.dumps({"train": {"Home_009_1": "hard"}, "test_arrangement": {}, "test_apartment": {}}),
            "train names scan 'Home_009_1', which is not in",
        ),
    ],
)
def test_malformed_splits_are_refused(tmp_path, splits, match):
    write_instance_id_map(tmp_path)
    make_scan(tmp_path, "Home_001_1")
    (tmp_path / "splits.json").write_text(splits)
    with pytest.raises(AvosError, match=match):
        open_world(tmp_path)


def test_non_world_is_refused(tmp_path):
    make_scan(tmp_path, "Home_001_1")
    with pytest.raises(AvosError, match=r"is not an AVD-format world: no instance_id_map\.txt"):
        open_world(tmp_path)
    with pytest.raises(AvosError, match="is not an AVD-format world"):
        open_world(tmp_path / "Home_001_1")
    (tmp_path / "instance_id_map.txt").write_text("background 0\nadvil_liqui_gels 2\n")
    with pytest.raises(AvosError, match="disagrees with AVD's instance ids"):
        open_world(tmp_path)
    (tmp_path / "instance_id_map.txt").write_text("background\n")
    with pytest.raises(AvosError, match="line 1 is 'background', not 'name id'"):
        open_world(tmp_path)
    write_instance_id_map(tmp_path)
    (tmp_path / "products" / "blue_cup").mkdir(parents=True)
    with pytest.raises(AvosError, match="blue_cup is not named after one of the 33 AVD instances"):
        open_world(tmp_path)


def test_generated_world_loads(tiny_world):
    assert tiny_world.scan_names
    for split in ("train", "test_arrangement", "test_apartment"):
        assert all(tiny_world.difficulty(s) in ("simple", "medium", "hard") for s in tiny_world.split(split))
    assert tiny_world.products and all(tiny_world.products.values())
    for name in tiny_world.scan_names:
        scan = load_quietly(tiny_world.root / name)  # validates rotations, pointers, boxes and files
        rgb = scan.rgb(0)
        assert rgb.shape == (scan.intrinsics.height, scan.intrinsics.width, 3)
        assert scan.depth(0).shape == rgb.shape[:2]
        assert set(scan.present_ids) >= set(np.flatnonzero(scan.has_box.any(axis=0)))
        moves = scan.moves
        # Forward then backward returns wherever both exist.
        start = np.flatnonzero(moves[:, F] >= 0)
        ahead = moves[start, F]
        both = moves[ahead, B] >= 0
        np.testing.assert_array_equal(moves[ahead[both], B], start[both])
        # One connected graph.
        seen = np.zeros(len(scan), dtype=bool)
        frontier = [0]
        seen[0] = True
        while frontier:
            nxt = moves[frontier].ravel()
            nxt = np.unique(nxt[(nxt >= 0) & ~seen[np.maximum(nxt, 0)]])
            seen[nxt] = True
            frontier = list(nxt)
        assert seen.all(), f"{name}: {int((~seen).sum())} images unreachable from image 0"


def _camera_coords(scan, i: int, points: np.ndarray) -> np.ndarray:
    return points @ scan.rotations[i].T + scan.translations[i]


def test_generated_poses_agree_with_moves_and_depth(tiny_world):
    scan = tiny_world.scan(tiny_world.scan_names[0])
    moves = scan.moves
    # Translations go where the camera frame says: forward is +z, right is +x, left is -x.
    for move, axis, sign in ((F, 2, 1), (B, 2, -1), (L, 0, -1), (R, 0, 1)):
        for i in np.flatnonzero(moves[:, move] >= 0)[:50]:
            offset = _camera_coords(scan, i, scan.positions[moves[i, move]])
            assert sign * offset[axis] > 0.8 * np.abs(offset).max()
    # Depth of image i, back-projected with R, t and the intrinsics, matches the depth seen after rotate_cw.
    fx, fy, cx, cy = scan.intrinsics[2:]
    errors = []
    for i in range(0, len(scan), 5):
        j, depth, other = moves[i, CW], scan.depth(i) * 1000, scan.depth(moves[i, CW]) * 1000
        v, u = np.nonzero(depth > 0)
        z = depth[v, u]
        cam = np.stack([(u + 0.5 - cx) / fx * z, (v + 0.5 - cy) / fy * z, z], axis=1)
        world = (cam - scan.translations[i]) @ scan.rotations[i]
        q = _camera_coords(scan, j, world)
        with np.errstate(divide="ignore", invalid="ignore"):
            uu, vv = np.floor(fx * q[:, 0] / q[:, 2] + cx), np.floor(fy * q[:, 1] / q[:, 2] + cy)
        inside = (q[:, 2] > 0) & (uu >= 0) & (uu < scan.intrinsics.width) & (vv >= 0) & (vv < scan.intrinsics.height)
        seen = other[vv[inside].astype(int), uu[inside].astype(int)]
        ok = seen > 0
        if ok.sum() >= 50:
            errors.append(np.median(np.abs(seen[ok] - q[inside, 2][ok]) / q[inside, 2][ok]))
    assert errors and np.median(errors) < 0.02
