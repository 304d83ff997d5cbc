"""avos cache-features: store round trip, resume, kill-and-restart identity, refusals, the CLI."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from avos import AvosError
from avos.dataset import open_world
from avos.dataset.instances import NUM_INSTANCES
from avos.perception.cache import CacheJob, cache_features
from avos.store import open_scan_features, open_store
from test_perception import classifier_file, fabricate_world, world_dir  # noqa: F401  (fixtures)
from typer.testing import CliRunner

SCANS = ("Home_001_1", "Home_001_2", "Home_002_1")


def tree_digest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` by relative path."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def gt_store(world_dir, classifier_file, tmp_path_factory) -> Path:  # noqa: F811
    out = tmp_path_factory.mktemp("store") / "gt"
    cache_features(CacheJob(str(world_dir), "gt", str(classifier_file), str(out)))
    return out


def test_store_round_trip(gt_store, world_dir):  # noqa: F811
    start = time.perf_counter()
    store = open_store(gt_store, proposals="gt")
    features = store.scan("Home_001_1")
    opened_in = time.perf_counter() - start
    assert opened_in < 1.0
    assert store.scan_names() == list(SCANS)
    assert store.info["world"] == str(world_dir.resolve())
    assert store.splits["test_arrangement"] == {"Home_001_2": "simple"}
    scan = open_world(world_dir).scan("Home_001_1")
    n = len(scan)
    assert isinstance(features.objects, np.memmap)  # memory-mapped, not read whole
    assert features.objects.shape == (n, NUM_INSTANCES, 4) and features.view.shape == (n, 1280)
    assert features.view.dtype == np.float16 and features.crops.dtype == np.float16
    np.testing.assert_array_equal(features.moves, scan.moves)
    np.testing.assert_allclose(features.positions[:12, 0], 0.0)
    np.testing.assert_allclose(features.positions[12:, 0], 0.4)  # metres
    assert features.image_names == scan.image_names
    assert features.present_names == list(scan.present_names)  # the targets a task may have
    # GT proposals: every class has a top box, on one of the image's GT boxes
    assert (features.crop_index >= 0).all() and features.crop_index.max() == len(features.crops) - 1
    for i in range(n):
        gt = scan.boxes[i][:, :4].astype(np.float32)
        assert all((box == gt).all(axis=1).any() for box in features.top_boxes[i])
        assert len(np.unique(features.crop_index[i])) <= len(gt)  # one crop per distinct box
        present = np.zeros(NUM_INSTANCES, bool)
        present[scan.boxes[i][:, 4] - 1] = True
        np.testing.assert_array_equal(features.in_view[i], present)  # no look-alikes in this world
    assert (features.declarable <= features.in_view).all()
    assert features.declarable.any()
    conf = features.objects[..., 3]
    assert ((conf >= 0) & (conf <= 1)).all()
    settings = features.manifest["settings"]
    assert settings["proposals"] == "gt" and settings["embedding_model"] == "efficientnet-lite0"
    assert settings["image_size"] == [192, 108] and len(settings["classifier_sha256"]) == 64


def test_second_run_skips_and_damage_is_redone(gt_store, world_dir, classifier_file, tmp_path):  # noqa: F811
    job = CacheJob(str(world_dir), "gt", str(classifier_file), str(gt_store))
    before = tree_digest(gt_store)
    assert cache_features(job)["computed"] == []
    victim = gt_store / "Home_002_1" / "objects.npy"
    victim.write_bytes(victim.read_bytes()[:-40])  # truncated
    with pytest.raises(AvosError, match="truncated or corrupted.*cache-features"):
        open_store(gt_store).scan("Home_002_1")
    summary = cache_features(job)
    assert summary["computed"] == ["Home_002_1"]
    assert tree_digest(gt_store) == before


def test_schema_1_scans_get_their_present_instances(gt_store, world_dir, classifier_file, tmp_path):  # noqa: F811
    old = tmp_path / "old"
    shutil.copytree(gt_store, old)
    path = old / "Home_001_1" / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["present_instances"]
    path.write_text(json.dumps(manifest | {"schema_version": 1}))
    with pytest.raises(AvosError, match="schema version 1 is not 2.*cache-features"):
        open_scan_features(old / "Home_001_1")
    summary = cache_features(CacheJob(str(world_dir), "gt", str(classifier_file), str(old)))
    assert summary["computed"] == [] and "Home_001_1" in summary["skipped"]
    assert tree_digest(old) == tree_digest(gt_store)


def test_other_settings_and_schema_are_refused(gt_store, tmp_path):
    with pytest.raises(AvosError, match="proposals='gt', not 'selective-search'.*cache-features"):
        open_store(gt_store, proposals="selective-search")
    with pytest.raises(AvosError, match="built with classifier_sha256=.*cache-features"):
        open_scan_features(gt_store / "Home_001_1", {"classifier_sha256": "0" * 64})
    copy = tmp_path / "copy"
    copy.mkdir()
    manifest = json.loads((gt_store / "Home_001_1" / "manifest.json").read_text())
    (copy / "manifest.json").write_text(json.dumps(manifest | {"schema_version": 0}))
    with pytest.raises(AvosError, match="schema version 0.*cache-features"):
        open_scan_features(copy)


def test_not_a_world_is_refused(tmp_path, classifier_file):  # noqa: F811
    with pytest.raises(AvosError, match="not an AVD-format world"):
        cache_features(CacheJob(str(tmp_path), "gt", str(classifier_file), str(tmp_path / "out")))


def test_killed_run_restarts_to_identical_output(world_dir, classifier_file, tmp_path):  # noqa: F811
    """Kill a run after its first scan, restart it: the same bytes as an uninterrupted run on two workers."""
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    cache_features(CacheJob(str(world_dir), "gt", str(classifier_file), str(whole)), workers=2)
    script = (
        "import sys; from avos.perception.cache import CacheJob, cache_features; "
        "cache_features(CacheJob(sys.argv[1], 'gt', sys.argv[2], sys.argv[3]))"
    )
    args = [sys.executable, "-c", script, str(world_dir), str(classifier_file), str(resumed)]
    process = subprocess.Popen(args)
    deadline = time.time() + 120
    while not (resumed / SCANS[0] / "manifest.json").exists() and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(0.2)  # into the next scan
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (resumed / "store.json").exists()  # killed before the end
    (resumed / f".{SCANS[1]}.x1y2.tmp" / SCANS[1]).mkdir(parents=True)  # as if killed while writing it
    summary = cache_features(CacheJob(str(world_dir), "gt", str(classifier_file), str(resumed)))
    assert SCANS[0] in summary["skipped"] and summary["computed"]
    assert tree_digest(resumed) == tree_digest(whole)


def test_selective_search_store_is_reproducible(world_dir, classifier_file, tmp_path):  # noqa: F811
    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        cache_features(CacheJob(str(world_dir), "selective-search", str(classifier_file), str(out)), scans=[SCANS[2]])
    assert tree_digest(first) == tree_digest(second)
    features = open_store(first, proposals="selective-search").scan(SCANS[2])
    assert features.manifest["settings"]["max_proposals"] == 300
    assert len(np.unique(features.top_boxes.reshape(-1, 4), axis=0)) > 30  # real proposals, not the GT boxes


def test_proposals_file_store(world_dir, classifier_file, tmp_path):  # noqa: F811
    scan = open_world(world_dir).scan("Home_002_1")
    boxes = {name: [[0, 0, 40, 40], [10, 10, 90, 60]] for name in scan.image_names}
    (tmp_path / "p.json").write_text(json.dumps(boxes))
    job = CacheJob(str(world_dir), "file", str(classifier_file), str(tmp_path / "s"), str(tmp_path / "p.json"))
    with pytest.raises(AvosError, match="no proposals for image"):  # the other scans are not listed
        cache_features(job)
    cache_features(job, scans=["Home_002_1"])
    features = open_store(tmp_path / "s", proposals="file").scan("Home_002_1")
    assert set(map(tuple, features.top_boxes.reshape(-1, 4).tolist())) <= {(0, 0, 40, 40), (10, 10, 90, 60)}


def test_cli_train_and_cache(world_dir, tmp_path):  # noqa: F811
    from avos_cli.main import app

    runner = CliRunner()
    model = tmp_path / "c.pt"
    result = runner.invoke(
        app,
        [
            "train-classifier",
            "--world",
            str(world_dir),
            "--out",
            str(model),
            "--samples",
            "600",
            "--epochs",
            "1",
        ],
    )
    assert result.exit_code == 0, result.output
    accuracy = json.loads(Path(f"{model}.eval.json").read_text())["accuracy"]
    assert accuracy["all"]["n"] > 0
    args = ["cache-features", "--world", str(world_dir), "--proposals", "gt", "--classifier", str(model)]
    result = runner.invoke(app, [*args, "--out", str(tmp_path / "store"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert open_store(tmp_path / "store").scan_names() == list(SCANS)
    result = runner.invoke(app, [*args[:-2], "--classifier", str(tmp_path / "none.pt"), "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "classifier file not found" in result.output
