"""``avos cache-features``: build a feature store for a world, scan by scan, in parallel and resumably.

Each scan is one work unit (:func:`avos.parallel.run_units`) written atomically by
:func:`avos.store.write_scan_features`. A scan whose folder is complete, checksum-verified and built with the
same settings is skipped (a schema-1 one gets its present instances added to its manifest); anything else
(missing, partial, corrupted, other settings) is redone. ``store.json`` is written last, so a store that opens
is a complete one. Every step is deterministic (fixed proposal order, one thread per worker), so a run killed
midway and restarted gives the same bytes as an uninterrupted one.
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import torch

from avos import AvosError
from avos.dataset.world import World, open_world
from avos.fileio import remove_leftovers
from avos.parallel import run_units
from avos.perception.classifier import InstanceClassifier, load_classifier
from avos.perception.embedding import EmbeddingModel, load_embedding_model
from avos.perception.features import DECLARABLE_IOU, scan_checksum, scan_features
from avos.perception.proposals import MAX_BOXES, METHODS, SEARCH_SCALE, SEARCH_WIDTH, make_proposer
from avos.store import (
    check_settings,
    file_sha256,
    read_manifest,
    upgrade_scan_features,
    verify_scan_features,
    write_scan_features,
    write_store_info,
)


@dataclass(frozen=True)
class CacheJob:
    """What a store is built from; picklable, so that it travels to worker processes."""

    world: str
    proposals: str
    classifier: str
    out: str
    proposals_file: str | None = None
    embedding: str = "efficientnet-lite0"
    embedding_weights: str | None = None


def single_thread() -> None:
    """One thread per process: workers share the cores, and results never depend on the thread count."""
    torch.set_num_threads(1)
    cv2.setNumThreads(1)


def _models(classifier: str, embedding: str, weights: str | None) -> tuple[InstanceClassifier, EmbeddingModel]:
    """The models, loaded once per process (and again if the classifier file is replaced)."""
    stamp = os.stat(classifier).st_mtime_ns if os.path.exists(classifier) else None
    return _load_models(classifier, stamp, embedding, weights)


@functools.lru_cache(maxsize=2)
def _load_models(classifier: str, stamp: int | None, embedding: str, weights: str | None):
    return load_classifier(classifier), load_embedding_model(embedding, weights)


@functools.lru_cache(maxsize=2)
def _proposer(method: str, proposals_file: str | None):
    return make_proposer(method, proposals_file)  # a proposals file is read once per worker, not per scan


def job_settings(job: CacheJob, classifier_sha: str, embedder: EmbeddingModel) -> dict:
    """The settings every scan of the store shares (the manifest adds the scan's own checksum)."""
    settings = {"proposals": job.proposals}
    if job.proposals == "selective-search":
        settings |= {"max_proposals": MAX_BOXES, "search_scale": SEARCH_SCALE, "search_max_width": SEARCH_WIDTH}
    if job.proposals == "file":
        settings["proposals_file_sha256"] = file_sha256(Path(job.proposals_file))
    return settings | {
        "classifier_sha256": classifier_sha,
        **embedder.settings(),
        "declarable_iou": DECLARABLE_IOU,
    }


def cache_scan(job: CacheJob, scan_name: str, settings: dict) -> tuple[str, int, float]:
    """Compute and write one scan's features (a work unit); returns (scan, images, seconds)."""
    single_thread()
    start = time.perf_counter()
    classifier, embedder = _models(job.classifier, job.embedding, job.embedding_weights)
    if classifier.sha256 != settings["classifier_sha256"]:
        raise AvosError(f"{job.classifier}: the classifier file changed during the run; run it again.")
    scan = open_world(job.world).scan(scan_name)
    propose = _proposer(job.proposals, job.proposals_file)
    arrays, size = scan_features(scan, propose, classifier, embedder)
    full = settings | {"source_sha256": scan_checksum(scan), "image_size": list(size)}
    write_scan_features(Path(job.out) / scan_name, scan_name, scan.image_names, arrays, full, scan.present_names)
    return scan_name, len(scan), time.perf_counter() - start


def is_done(scan_dir: Path, expected: dict) -> bool:
    """Whether a scan folder is complete, verified and built with ``expected`` settings."""
    try:
        check_settings(read_manifest(scan_dir), expected, scan_dir)
    except AvosError:
        return False
    return verify_scan_features(scan_dir)


def cache_features(
    job: CacheJob,
    workers: int = 1,
    scans: list[str] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_scan: Callable[[str, int, float], None] | None = None,
    executor: str = "local",
    ray_address: str | None = None,
) -> dict:
    """Build (or finish) the feature store ``job.out`` for ``job.world``.

    Parameters
    ----------
    job
        World, proposal method, classifier and output folder.
    workers
        Worker processes (one scan each at a time); 1 runs in this process.
    scans
        Only these scans (default: every scan of the world).
    on_start
        Called once with (images to compute, images already done) for a progress bar.
    on_scan
        Called after each computed scan with (scan, images, seconds).
    executor, ray_address
        Local worker processes or Ray tasks (:func:`avos.parallel.run_units`); the same bytes either way.

    Returns
    -------
    dict
        ``{"computed": [...], "skipped": [...], "store": path}``.
    """
    world = open_world(job.world)
    if job.proposals not in METHODS:
        raise AvosError(f"--proposals {job.proposals!r}: unknown; use one of {', '.join(METHODS)}.")
    _proposer(job.proposals, job.proposals_file)  # refuse a bad proposals file before any work
    single_thread()
    classifier, embedder = _models(job.classifier, job.embedding, job.embedding_weights)
    settings = job_settings(job, classifier.sha256, embedder)
    names = _scans_to_build(world, scans)
    out = Path(job.out)
    remove_leftovers(out)
    todo, skipped = [], []
    for name in names:
        scan = world.scan(name)
        expected = settings | {"source_sha256": scan_checksum(scan)}
        done = is_done(out / name, expected) or upgrade_scan_features(out / name, expected, scan.present_names)
        (skipped if done else todo).append(name)
    todo.sort(key=lambda s: -len(world.scan(s)))  # largest first: the workers finish closer together
    if on_start:
        on_start(sum(len(world.scan(s)) for s in todo), sum(len(world.scan(s)) for s in skipped))
    for _, (name, count, seconds) in run_units(
        cache_scan, [(job, s, settings) for s in todo], workers, executor, ray_address
    ):
        if on_scan:
            on_scan(name, count, seconds)
    write_store_info(
        out,
        {
            "proposals": job.proposals,
            "splits": world.splits,
            "world": str(Path(job.world).resolve()),
            "scans": names,
            "settings": settings,
        },
    )
    return {"computed": todo, "skipped": skipped, "store": str(out)}


def _scans_to_build(world: World, scans: list[str] | None) -> list[str]:
    if scans is None:
        return list(world.require_scans())
    world.require_scans()
    unknown = [s for s in scans if s not in world.scan_names]
    if unknown:
        raise AvosError(f"{world.root}: no scans {unknown}; it holds {', '.join(world.scan_names)}.")
    return list(scans)
