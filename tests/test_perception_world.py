"""Perception on a generated ``tiny`` world, end to end (slow: the world takes about a minute to render)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch
from avos.dataset import open_world
from avos.perception.cache import CacheJob, cache_features
from avos.perception.classifier import load_classifier
from avos.perception.proposals import proposal_recall, selective_search
from avos.perception.training import gt_crop_accuracy, train_classifier
from avos.store import open_store

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tiny_world(tmp_path_factory) -> Path:
    from avos.synthetic.world import make_world

    root = tmp_path_factory.mktemp("tiny")
    make_world(root, preset="tiny", seed=0, workers=2)
    return root


def test_tiny_world_classifier_proposals_and_stores(tiny_world, tmp_path):
    torch.set_num_threads(1)
    world = open_world(tiny_world)
    model = tmp_path / "classifier.pt"
    train_classifier(tiny_world / "products", world, model, samples=20000, epochs=6)
    test_scans = world.split("test_arrangement") + world.split("test_apartment")
    accuracy = gt_crop_accuracy(load_classifier(model), world, test_scans)
    assert accuracy["<=3"]["top1"] > 0.5  # chance is 1/33
    scan = world.scan(test_scans[0])
    indices = range(0, len(scan), 7)
    recall = proposal_recall([selective_search(scan.rgb(i)) for i in indices], [scan.boxes[i] for i in indices])
    assert recall > 0  # tiny images are searched at 107 px wide: few hits (the small world: 15%)
    for method in ("gt", "selective-search"):
        start = time.perf_counter()
        cache_features(CacheJob(str(tiny_world), method, str(model), str(tmp_path / method)), workers=2)
        assert time.perf_counter() - start < 120  # 60 s on two free cores; the margin is for a busy machine
        store = open_store(tmp_path / method, proposals=method)
        features = store.scan(test_scans[0])
        assert features.declarable.any() and (features.declarable <= features.in_view).all()
        assert np.isfinite(features.objects).all()
