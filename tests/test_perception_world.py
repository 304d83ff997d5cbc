"""Perception on the generated ``tiny`` world (conftest's 96×54 one): classifier, both proposal types, stores."""

from __future__ import annotations

import numpy as np
import torch
from avos.dataset.instances import NUM_INSTANCES
from avos.perception.cache import CacheJob, cache_features
from avos.perception.classifier import load_classifier
from avos.perception.training import gt_crop_accuracy, train_classifier
from avos.store import open_store


def test_generated_world_end_to_end(tiny_world_path, tiny_world, tmp_path):
    torch.set_num_threads(1)
    model = tmp_path / "classifier.pt"
    train_classifier(tiny_world_path / "products", tiny_world, model, samples=1500, epochs=2)
    test_scan = tiny_world.split("test_arrangement")[0]
    accuracy = gt_crop_accuracy(load_classifier(model), tiny_world, [test_scan])
    assert accuracy["all"]["top1"] > 3 / NUM_INSTANCES  # objects of a few pixels, a short training: ~0.3
    for method in ("gt", "selective-search"):
        cache_features(CacheJob(str(tiny_world_path), method, str(model), str(tmp_path / method)), scans=[test_scan])
        features = open_store(tmp_path / method, proposals=method).scan(test_scan)
        scan = tiny_world.scan(test_scan)
        assert features.num_images == len(scan) and np.isfinite(features.objects).all()
        assert (features.declarable <= features.in_view).all() and features.in_view.any()
        np.testing.assert_array_equal(features.moves, scan.moves)
        assert np.isfinite(features.positions).all() and np.isfinite(features.headings).all()
