"""avos.perception: proposals, embeddings, the instance classifier and one scan's features.

The tests fabricate a small AVD-format world (:func:`fabricate_world`): coloured striped "products" on
textured backgrounds, with their product images on white, so that they run in seconds.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from avos import AvosError
from avos.dataset import open_world, write_instance_id_map, write_scan_metadata
from avos.dataset.instances import (
    INSTANCE_NAMES,
    NUM_INSTANCES,
    box_difficulty,
    depth_name,
    group_matrix,
    image_name,
)
from avos.perception.classifier import InstanceClassifier, InstanceNet, load_classifier, normalise_crops
from avos.perception.embedding import crop_resize, load_embedding_model
from avos.perception.features import declarable_mask, object_table, top_boxes_per_class
from avos.perception.proposals import (
    box_iou,
    gt_proposals,
    load_proposal_file,
    make_proposer,
    proposal_recall,
    selective_search,
)
from avos.perception.training import gt_crop_accuracy, list_products, train_classifier

W, H = 192, 108
INSTANCES = (2, 5, 14, 21, 25, 26)  # the fabricated world's products


def design(instance_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Two colours per instance (fixed, well apart), striped horizontally."""
    rng = np.random.default_rng(instance_id)
    return rng.integers(0, 256, 3), rng.integers(0, 256, 3)


def product_pattern(instance_id: int, w: int, h: int) -> np.ndarray:
    a, b = design(instance_id)
    rows = (np.arange(h) * 4 // max(h, 1)) % 2
    return np.where(rows[:, None, None] == 0, a, b).repeat(w, axis=1).astype(np.uint8)


def fabricate_scan(root: Path, home: int, number: int, seed: int, positions: int = 2) -> None:
    """A scan of ``positions`` × 12 images with 1–3 products each."""
    rng = np.random.default_rng(seed)
    name = f"Home_{home:03d}_{number}"
    scan_dir = root / name
    (scan_dir / "jpg_rgb").mkdir(parents=True)
    (scan_dir / "high_res_depth").mkdir()
    n = positions * 12
    names = [image_name(0, home, number, i + 1) + ".jpg" for i in range(n)]
    moves = np.full((n, 6), -1)
    for p in range(positions):
        for h in range(12):
            i = p * 12 + h
            moves[i, 4] = p * 12 + (h - 1) % 12  # rotate_ccw
            moves[i, 5] = p * 12 + (h + 1) % 12  # rotate_cw
            if p + 1 < positions:
                moves[i, 0], moves[i + 12, 1] = i + 12, i
    boxes = []
    backdrop = cv2.resize(rng.integers(60, 200, (9, 16, 3)).astype(np.uint8), (W, H))
    for i in range(n):
        img = np.clip(backdrop.astype(int) + rng.integers(-10, 10, (H, W, 3)), 0, 255).astype(np.uint8)
        image_boxes = []
        for k, instance_id in enumerate(rng.choice(INSTANCES, size=rng.integers(1, 4), replace=False)):
            w, h = int(rng.integers(22, 50)), int(rng.integers(26, 60))
            x0 = int(k * W / 3 + rng.integers(0, W / 3 - w))
            y0 = int(rng.integers(0, H - h))
            img[y0 : y0 + h, x0 : x0 + w] = product_pattern(int(instance_id), w, h)
            image_boxes.append([x0, y0, x0 + w, y0 + h, int(instance_id), box_difficulty(w, h, W)])
        boxes.append(np.array(image_boxes, np.int64))
        cv2.imwrite(str(scan_dir / "jpg_rgb" / names[i]), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(scan_dir / "high_res_depth" / depth_name(names[i])), np.zeros((H, W), np.uint16))
    heading = np.tile(np.arange(12) * np.pi / 6, positions)
    write_scan_metadata(
        scan_dir,
        image_names=names,
        moves=moves,
        boxes=boxes,
        world_pos_mm=np.stack([np.repeat(np.arange(positions) * 400.0, 12), np.full(n, 1000.0), np.zeros(n)], 1),
        directions=np.stack([np.cos(heading), np.zeros(n), np.sin(heading)], 1),
        intrinsics=(W, H, 100.0, 100.0, W / 2 - 0.5, H / 2 - 0.5),
        present_names=[INSTANCE_NAMES[i - 1] for i in INSTANCES],
    )


def fabricate_world(root: Path) -> Path:
    """Three small scans (train: 24 images, new arrangement and new apartment: 12) and product images."""
    write_instance_id_map(root)
    fabricate_scan(root, 1, 1, seed=1)
    fabricate_scan(root, 1, 2, seed=2, positions=1)
    fabricate_scan(root, 2, 1, seed=3, positions=1)
    splits = {
        "train": {"Home_001_1": "simple"},
        "test_arrangement": {"Home_001_2": "simple"},
        "test_apartment": {"Home_002_1": "simple"},
    }
    (root / "splits.json").write_text(json.dumps(splits))
    for instance_id in INSTANCES:
        folder = root / "products" / INSTANCE_NAMES[instance_id - 1]
        folder.mkdir(parents=True)
        for view, (w, h) in enumerate(((60, 80), (50, 90), (70, 70))):
            img = np.full((120, 120, 3), 255, np.uint8)
            img[20 : 20 + h, 25 : 25 + w] = product_pattern(instance_id, w, h)
            cv2.imwrite(str(folder / f"view_{view}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return root


# test_cache.py imports these fixtures too; they build once per session in fixed folders, not once per module.
@pytest.fixture(scope="session")
def world_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.getbasetemp() / "perception_world"
    if not (root / "splits.json").exists():
        root.mkdir()
        fabricate_world(root)
    return root


@pytest.fixture(scope="session")
def classifier_file(world_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.getbasetemp() / "perception_classifier.pt"
    if not out.exists():
        torch.set_num_threads(1)
        train_classifier(world_dir / "products", open_world(world_dir), out, samples=2000, epochs=3)
    return out


# --- proposals ---------------------------------------------------------------------------------------------


def test_box_iou_values():
    a = np.array([[0, 0, 10, 10], [0, 0, 0, 0]])
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
    iou = box_iou(a, b)
    np.testing.assert_allclose(iou[0], [1.0, 50 / 150, 0.0])
    np.testing.assert_allclose(iou[1], [0.0, 0.0, 0.0])


def test_gt_proposals_are_the_boxes():
    gt = np.array([[1, 2, 30, 40, 5, 3], [50, 10, 80, 60, 7, 2]])
    np.testing.assert_array_equal(gt_proposals(gt), gt[:, :4].astype(np.float32))
    assert gt_proposals(np.zeros((0, 6))).shape == (0, 4)


def test_selective_search_is_bounded_deterministic_and_finds_objects(world_dir):
    scan = open_world(world_dir).scan("Home_001_1")
    found, gts = [], []
    for i in range(6):
        rgb = scan.rgb(i)
        boxes = selective_search(rgb)
        assert 0 < len(boxes) <= 300
        assert (boxes[:, 0] >= 0).all() and (boxes[:, 2] <= W).all() and (boxes[:, 3] <= H).all()
        assert (boxes[:, 2] > boxes[:, 0]).all() and (boxes[:, 3] > boxes[:, 1]).all()
        np.testing.assert_array_equal(boxes, selective_search(rgb))  # OpenCV alone reorders per call
        assert len(selective_search(rgb, max_boxes=5)) == 5
        found.append(boxes)
        gts.append(scan.boxes[i])
    assert proposal_recall(found, gts) > 0.5  # flat-coloured products on a smooth background


def test_proposal_recall_counts_boxes():
    gt = [np.array([[0, 0, 10, 10, 1, 1], [20, 20, 30, 30, 2, 1]])]
    assert proposal_recall([np.array([[0, 0, 10, 11]])], gt) == 0.5
    assert proposal_recall([np.zeros((0, 4))], gt) == 0.0


def test_proposals_file_json_and_npz(tmp_path):
    name = image_name(0, 1, 1, 1) + ".jpg"
    (tmp_path / "p.json").write_text(json.dumps({name: [[1, 2, 3, 4, 0.9], [5, 6, 7, 8, 0.1]]}))
    np.savez(tmp_path / "p.npz", **{name: np.array([[1, 2, 3, 4]], np.float32)})
    from_json = make_proposer("file", tmp_path / "p.json")
    np.testing.assert_array_equal(from_json(name, None, None), [[1, 2, 3, 4], [5, 6, 7, 8]])
    np.testing.assert_array_equal(make_proposer("file", tmp_path / "p.npz")(name[:-4], None, None), [[1, 2, 3, 4]])
    with pytest.raises(AvosError, match="no proposals for image"):
        from_json(image_name(0, 1, 1, 2) + ".jpg", None, None)


@pytest.mark.parametrize(
    ("content", "suffix", "match"),
    [
        ("{not json", ".json", "not valid JSON"),
        ("[1, 2]", ".json", "keyed by image name"),
        ('{"a.jpg": [[1, 2, 3]]}', ".json", r"shape \(1, 3\)"),
        ("x", ".txt", "must end in .json or .npz"),
    ],
)
def test_bad_proposals_files_are_refused(tmp_path, content, suffix, match):
    path = tmp_path / f"p{suffix}"
    path.write_text(content)
    with pytest.raises(AvosError, match=match):
        load_proposal_file(path)


def test_proposer_refusals(tmp_path):
    with pytest.raises(AvosError, match="unknown"):
        make_proposer("rpn")
    with pytest.raises(AvosError, match="--proposals-file"):
        make_proposer("file")
    with pytest.raises(AvosError, match="not found"):
        make_proposer("file", tmp_path / "missing.json")


# --- embeddings --------------------------------------------------------------------------------------------


def test_efficientnet_loads_offline(monkeypatch):
    """The pretrained weights come from the installed package: no network, no hub."""
    torch.set_num_threads(1)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")

    def no_network(*args, **kwargs):
        raise OSError("network unreachable (test)")

    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    model = load_embedding_model("efficientnet-lite0")
    rgb = np.random.default_rng(0).integers(0, 256, (108, 192, 3)).astype(np.uint8)
    view = model.embed_view(rgb)
    crops = model.embed_crops(rgb, np.array([[0, 0, 50, 50], [10, 20, 100, 90]], np.float32))
    assert view.shape == (1280,) and crops.shape == (2, 1280)
    assert np.isfinite(view).all() and view.std() > 0
    assert not np.allclose(crops[0], crops[1])
    np.testing.assert_array_equal(view, model.embed_view(rgb))
    assert model.settings()["embedding_model"] == "efficientnet-lite0"


def test_inception_needs_torchvision_or_weights(tmp_path):
    try:
        import torchvision  # noqa: F401
    except ImportError:
        with pytest.raises(AvosError, match="pip install torchvision"):
            load_embedding_model("inception-v3", tmp_path / "w.pth")
    else:
        with pytest.raises(AvosError, match="weights file not found"):
            load_embedding_model("inception-v3", tmp_path / "missing.pth")
    with pytest.raises(AvosError, match="unknown model"):
        load_embedding_model("resnet")


def test_crop_resize_handles_edges():
    rgb = np.arange(20 * 30 * 3, dtype=np.uint8).reshape(20, 30, 3)
    crops = crop_resize(rgb, np.array([[0, 0, 30, 20], [-5, -5, 2.5, 3.2], [29.5, 19.5, 29.5, 19.5]]), 8)
    assert crops.shape == (3, 8, 8, 3)
    np.testing.assert_array_equal(crops[2], np.broadcast_to(rgb[19, 29], (8, 8, 3)))


# --- classifier --------------------------------------------------------------------------------------------


def test_classifier_beats_chance_on_scene_crops(world_dir, classifier_file):
    """Trained on product images only, it recognises the products in the (unseen) test scans."""
    classifier = load_classifier(classifier_file)
    world = open_world(world_dir)
    accuracy = gt_crop_accuracy(classifier, world, ["Home_001_2", "Home_002_1"])
    assert accuracy["all"]["n"] > 40
    assert accuracy["all"]["top1"] > 0.5  # chance is 1/33
    assert classifier.meta["instances"] == list(INSTANCES)


def test_classifier_confidences_are_a_softmax_without_background(classifier_file):
    classifier = load_classifier(classifier_file)
    crops = np.random.default_rng(0).integers(0, 256, (5, 32, 32, 3)).astype(np.uint8)
    scores = classifier.score_crops(crops)
    assert scores.shape == (5, NUM_INSTANCES)
    assert (scores >= 0).all() and (scores.sum(axis=1) <= 1 + 1e-5).all()
    with torch.inference_mode():  # the fused scoring net computes what the trained net does
        reference = torch.softmax(classifier.net.eval()(normalise_crops(crops)), dim=1)[:, 1:].numpy()
    np.testing.assert_allclose(scores, reference, atol=1e-4)


def test_classifier_file_refusals(tmp_path):
    with pytest.raises(AvosError, match="not found"):
        load_classifier(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(AvosError, match="not a readable classifier"):
        load_classifier(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(AvosError, match="not an avos instance classifier"):
        load_classifier(tmp_path / "other.pt")


def test_products_folder_refusals(tmp_path):
    with pytest.raises(AvosError, match="products folder not found"):
        list_products(tmp_path / "none")
    (tmp_path / "p" / "not_a_product").mkdir(parents=True)
    with pytest.raises(AvosError, match="not named after one of the 33"):
        list_products(tmp_path / "p")


# --- per-image features ------------------------------------------------------------------------------------


def test_top_box_per_class_and_table():
    boxes = np.array([[0, 0, 10, 20], [50, 40, 100, 100]], np.float32)
    conf = np.zeros((2, NUM_INSTANCES), np.float32)
    conf[0, 4], conf[1, 4], conf[1, 9] = 0.7, 0.2, 0.9
    best, best_conf = top_boxes_per_class(boxes, conf)
    np.testing.assert_array_equal(best[4], boxes[0])
    np.testing.assert_array_equal(best[9], boxes[1])
    table = object_table(best, best_conf, 200, 100)
    np.testing.assert_allclose(table[4], [5 / 200, 10 / 100, 200 / 20000, 0.7])
    np.testing.assert_allclose(table[9], [75 / 200, 70 / 100, 3000 / 20000, 0.9])
    none_boxes, none_conf = top_boxes_per_class(np.zeros((0, 4), np.float32), np.zeros((0, NUM_INSTANCES)))
    absent = object_table(none_boxes, none_conf, 200, 100)
    np.testing.assert_array_equal(absent, np.tile([-1, -1, -1, 0], (NUM_INSTANCES, 1)))


def test_declarable_uses_the_look_alike_group():
    top = np.full((NUM_INSTANCES, 4), -1, np.float32)
    top[21] = [0, 0, 10, 10]  # softsoap_clear's top box (id 22)
    top[4] = [0, 0, 10, 10]  # coca_cola's top box on the same soap bottle (id 5)
    top[13] = [0, 0, 4, 10]  # mahatma_rice: IoU 0.4 with its own GT box
    gt = np.array([[0, 0, 10, 10, 23, 1], [0, 0, 5, 10, 14, 1]])  # softsoap_gold, mahatma_rice
    mask = declarable_mask(top, gt, group_matrix())
    assert mask[21] and mask[13]  # a look-alike counts; IoU 0.8 > 0.3
    assert not mask[4]  # the box is right, the class is not
    assert mask.sum() == 2


def test_classifier_scores_every_proposal(world_dir, classifier_file):
    scan = open_world(world_dir).scan("Home_001_1")
    classifier = load_classifier(classifier_file)
    rgb = scan.rgb(0)
    boxes = selective_search(rgb)
    scores = classifier.score(rgb, boxes)
    assert scores.shape == (len(boxes), NUM_INSTANCES)
    assert classifier.score(rgb, np.zeros((0, 4))).shape == (0, NUM_INSTANCES)
    assert isinstance(classifier, InstanceClassifier) and isinstance(classifier.net, InstanceNet)


def test_bench_features_times_every_stage(world_dir, classifier_file):
    from avos.perception.bench import bench_features, projected_seconds

    figures = bench_features(str(world_dir), str(classifier_file), images_per_scan=2)
    assert figures["images"] == 6
    for method, result in figures["methods"].items():
        assert result["per_image"]["total"] > 0 and result["per_image"]["view_embedding"] > 0
        assert ("recall_iou_0.5" in result) == (method != "gt")
    assert projected_seconds(0.1, [100, 10, 10], 2, 1.0) == 11.0  # the largest scan bounds the time


def test_projected_times_cover_the_world_timed(world_dir):
    from avos.perception.bench import projected_seconds, projected_times

    world = open_world(world_dir)
    images = [len(world.scan(s)) for s in world.scan_names]
    figures = {"load_seconds": 2.0, "methods": {"gt": {"per_image": {"total": 0.5}}, "ss": {"per_image": {"total": 1}}}}
    projected = projected_times(figures, world_dir, cores=2)
    assert projected[f"this world ({world_dir.name})"] == {
        "images": sum(images),
        "gt": projected_seconds(0.5, images, 2, 2.0),
        "ss": projected_seconds(1, images, 2, 2.0),
    }
