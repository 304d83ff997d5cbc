"""``avos bench features``: seconds per image of each perception stage, and projected store build times."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from avos.dataset.world import open_world
from avos.perception.cache import single_thread
from avos.perception.classifier import load_classifier
from avos.perception.embedding import load_embedding_model
from avos.perception.features import STAGES, scan_features
from avos.perception.proposals import make_proposer, proposal_recall


def bench_features(
    world_root: str,
    classifier_path: str,
    methods: tuple[str, ...] = ("gt", "selective-search"),
    images_per_scan: int = 8,
    embedding: str = "efficientnet-lite0",
) -> dict:
    """Time :func:`~avos.perception.features.scan_features` stage by stage on a sample of every scan's images.

    One thread, as each ``cache-features`` worker runs. Stage times are CPU seconds (robust to other load on
    the machine); ``wall_per_image`` is the elapsed time. Returns ``{"images": n, "load_seconds": s,
    "methods": {method: {"per_image": {stage: s, "total": s}, "wall_per_image": s, "crops_per_image": k,
    "recall_iou_0.5": r}}}`` (recall for proposal methods other than ``gt``, on the same images).
    """
    single_thread()
    start = time.perf_counter()
    classifier = load_classifier(classifier_path)
    embedder = load_embedding_model(embedding)
    load_seconds = time.perf_counter() - start
    world = open_world(world_root)
    samples = []
    for name in world.scan_names:
        scan = world.scan(name)
        count = min(images_per_scan, len(scan))
        samples.append((scan, np.linspace(0, len(scan) - 1, count).round().astype(int).tolist()))
    n = sum(len(indices) for _, indices in samples)
    results = {}
    for method in methods:
        propose = make_proposer(method)
        timings: dict[str, float] = {}
        crops = 0
        wall = time.perf_counter()
        for scan, indices in samples:
            arrays, _ = scan_features(scan, propose, classifier, embedder, timings=timings, images=indices)
            crops += len(arrays["crops"])
        wall = (time.perf_counter() - wall) / n
        per_image = {stage: timings.get(stage, 0.0) / n for stage in STAGES}
        per_image["total"] = sum(per_image.values())
        results[method] = {"per_image": per_image, "wall_per_image": wall, "crops_per_image": crops / n}
        if method != "gt":  # share of GT boxes with a proposal of IoU > 0.5 (the paper's RPN: 15%)
            proposals = [propose(s.image_names[i], s.rgb(i), s.boxes[i]) for s, idx in samples for i in idx]
            results[method]["recall_iou_0.5"] = proposal_recall(
                proposals, [s.boxes[i] for s, idx in samples for i in idx]
            )
    return {"images": n, "load_seconds": load_seconds, "methods": results}


def preset_image_counts(width: int, height: int, seed: int = 0) -> dict[str, list[int]]:
    """Images per scan of each synthetic world preset at ``width``×``height`` (layouts only, nothing rendered).

    Only presets of that resolution are listed: time per image depends on it (selective search runs at 5/12
    of the width), so a benchmark on a world projects only to worlds of its own resolution.
    """
    from avos.synthetic.posegraph import HEADINGS, build_pose_graph
    from avos.synthetic.scan import layout_scan
    from avos.synthetic.scene import free_floor
    from avos.synthetic.world import PRESETS, world_specs

    counts = {}
    for preset in (name for name, p in PRESETS.items() if (p.width, p.height) == (width, height)):
        counts[preset] = []
        for split in world_specs(PRESETS[preset], seed).values():
            for spec in split.values():
                apartment, arrangement, rngs = layout_scan(spec)
                clearance, bounds = free_floor(apartment, arrangement)
                positions, _ = build_pose_graph(clearance, bounds, spec.spacing, rngs["positions"])
                counts[preset].append(len(positions) * HEADINGS)
    return counts


def projected_seconds(per_image: float, scan_images: list[int], cores: int, load_seconds: float) -> float:
    """Wall time of ``cache-features --workers cores`` for scans of ``scan_images`` images.

    A scan is one work unit, so the largest scan bounds the time from below, however many cores there are.
    """
    return max(sum(scan_images) / cores, max(scan_images)) * per_image + load_seconds


def projected_times(figures: dict, world_root: str | Path, cores: int) -> dict[str, dict]:
    """Projected ``cache-features`` wall times on ``cores`` workers for the world timed and for the synthetic
    presets of its resolution (:func:`preset_image_counts`).

    Parameters
    ----------
    figures
        :func:`bench_features`' result on ``world_root``.
    world_root
        The world timed.
    cores
        Workers the projection assumes.

    Returns
    -------
    dict
        Per world (``this world (NAME)``, ``PRESET preset (W×H)``): ``{"images": total, METHOD: seconds, ...}``
        (:func:`projected_seconds` of each method's time per image).
    """
    world = open_world(world_root)
    sizes = {f"this world ({Path(world_root).name})": [len(world.scan(s)) for s in world.scan_names]}
    camera = world.scan(world.scan_names[0]).intrinsics
    presets = preset_image_counts(camera.width, camera.height)
    sizes.update({f"{name} preset ({camera.width}×{camera.height})": n for name, n in presets.items()})
    return {
        name: {"images": sum(images)}
        | {
            method: projected_seconds(v["per_image"]["total"], images, cores, figures["load_seconds"])
            for method, v in figures["methods"].items()
        }
        for name, images in sizes.items()
    }
