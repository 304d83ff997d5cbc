"""One scan's feature-store arrays (:mod:`avos.store`): proposals → classifier → top box per class → y parts.

Per image: the proposals are scored with 33 confidences; each class keeps its highest-confidence proposal
(one proposal may be the top box of several classes); the 33×4 table (centre x / W, centre y / H,
w·h / (W·H), confidence) and the top boxes are stored, with the embedding of the whole image and one crop
embedding per distinct top box. ``declarable`` (docs/guides/task.md, "The task") asks whether the class's top box has
IoU > 0.3 with a ground-truth box of the class's look-alike group; ``in_view`` whether the image holds such a box
at all.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable

import numpy as np

from avos.dataset.instances import NUM_INSTANCES, group_matrix
from avos.dataset.scan import Scan
from avos.perception.classifier import InstanceClassifier
from avos.perception.embedding import EmbeddingModel
from avos.perception.proposals import Proposer, box_iou

DECLARABLE_IOU = 0.3
STAGES = ("decode", "proposals", "classify", "view_embedding", "crop_embedding", "tables")


def scan_checksum(scan: Scan) -> str:
    """SHA-256 of the scan's annotations.json and its image list (not of every JPEG: that would be slow)."""
    digest = hashlib.sha256((scan.path / "annotations.json").read_bytes())
    digest.update("\n".join(scan.image_names).encode())
    return digest.hexdigest()


def top_boxes_per_class(boxes: np.ndarray, confidences: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each class's highest-confidence proposal: boxes ``[33, 4]`` and confidences ``[33]``.

    With no proposals every class is absent: boxes -1 and confidence 0.
    """
    if len(boxes) == 0:
        return np.full((NUM_INSTANCES, 4), -1, np.float32), np.zeros(NUM_INSTANCES, np.float32)
    top = confidences.argmax(axis=0)  # first maximum on ties: deterministic
    return boxes[top].astype(np.float32), confidences[top, np.arange(NUM_INSTANCES)].astype(np.float32)


def object_table(top_boxes: np.ndarray, top_conf: np.ndarray, width: int, height: int) -> np.ndarray:
    """The [33, 4] table of docs/guides/task.md ("What the agent observes"): cx / W, cy / H, w·h / (W·H), confidence;
    -1, -1, -1, 0 if absent."""
    x0, y0, x1, y1 = top_boxes.T
    table = np.stack(
        [(x0 + x1) / 2 / width, (y0 + y1) / 2 / height, (x1 - x0) * (y1 - y0) / (width * height), top_conf],
        axis=1,
    ).astype(np.float32)
    absent = top_boxes[:, 0] < 0
    table[absent] = (-1, -1, -1, 0)
    return table


def declarable_mask(top_boxes: np.ndarray, gt_boxes: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Bool [33]: class c's top box has IoU > 0.3 with a GT box of a member of c's group (docs/guides/task.md,
    "The task")."""
    if len(gt_boxes) == 0:
        return np.zeros(NUM_INSTANCES, bool)
    iou = box_iou(top_boxes, gt_boxes[:, :4])  # [33, k]; an absent class's -1 box has IoU 0
    same_group = groups[1:, gt_boxes[:, 4]]  # [33, k]
    return ((iou > DECLARABLE_IOU) & same_group).any(axis=1)


def scan_features(
    scan: Scan,
    propose: Proposer,
    classifier: InstanceClassifier,
    embedder: EmbeddingModel,
    timings: dict[str, float] | None = None,
    images: list[int] | None = None,
    on_image: Callable[[int], None] | None = None,
) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    """Compute the store arrays of one scan.

    Parameters
    ----------
    scan
        The scan (from :func:`avos.dataset.load_scan`).
    propose
        From :func:`avos.perception.proposals.make_proposer`.
    classifier, embedder
        The instance classifier and the embedding CNN.
    timings
        If given, CPU seconds per stage (:data:`STAGES`) are added into it (for ``avos bench features``).
    images
        Only these image indices (benchmarks); the default is every image, as the store needs.
    on_image
        Called with the image index after each image.

    Returns
    -------
    arrays, image_size
        Every array of :data:`avos.store.ARRAY_DTYPES`, and the images' (width, height).
    """
    indices = list(range(len(scan))) if images is None else list(images)
    groups = group_matrix()
    n, c = len(indices), NUM_INSTANCES
    objects = np.empty((n, c, 4), np.float32)
    top_boxes = np.empty((n, c, 4), np.float32)
    view = np.empty((n, embedder.dim), np.float16)
    crop_index = np.empty((n, c), np.int32)
    declarable = np.empty((n, c), bool)
    crops: list[np.ndarray] = []
    num_crops = 0
    size = None
    clock = _Clock(timings)
    for row, i in enumerate(indices):
        gt = scan.boxes[i]
        rgb = scan.rgb(i)
        if size is None:
            size = (rgb.shape[1], rgb.shape[0])
        elif size != (rgb.shape[1], rgb.shape[0]):
            raise ValueError(f"{scan.rgb_path(i)}: image size differs from the scan's first image")
        clock.lap("decode")
        boxes = np.asarray(propose(scan.image_names[i], rgb, gt), np.float32).reshape(-1, 4)
        clock.lap("proposals")
        confidences = classifier.score(rgb, boxes)
        clock.lap("classify")
        view[row] = embedder.embed_view(rgb)
        clock.lap("view_embedding")
        best, best_conf = top_boxes_per_class(boxes, confidences)
        if len(boxes):
            distinct, inverse = np.unique(best, axis=0, return_inverse=True)
            crops.append(embedder.embed_crops(rgb, distinct).astype(np.float16))
            crop_index[row] = num_crops + inverse.reshape(-1)
            num_crops += len(distinct)
        else:
            crop_index[row] = -1
        clock.lap("crop_embedding")
        top_boxes[row] = best
        objects[row] = object_table(best, best_conf, *size)
        declarable[row] = declarable_mask(best, gt, groups)
        clock.lap("tables")
        if on_image:
            on_image(i)
    in_view = scan.has_box[indices].astype(np.float32) @ groups[1:].T.astype(np.float32) > 0
    arrays = {
        "objects": objects,
        "top_boxes": top_boxes,
        "view": view,
        "crop_index": crop_index,
        "crops": np.concatenate(crops) if crops else np.zeros((0, embedder.dim), np.float16),
        "declarable": declarable,
        "in_view": in_view,
        "moves": scan.moves[indices],
        "positions": (scan.positions[indices][:, [0, 2]] / 1000.0).astype(np.float32),  # mm → m
        "headings": scan.headings[indices].astype(np.float32),
    }
    return arrays, size or (scan.intrinsics.width, scan.intrinsics.height)


class _Clock:
    """Adds the CPU seconds since the last lap to ``timings[stage]`` (does nothing without ``timings``).

    CPU time of this process, not wall time: on a shared machine it is what the stage would take on a core
    of its own (every stage runs in one thread).
    """

    def __init__(self, timings: dict[str, float] | None):
        self.timings = timings
        self.last = time.process_time()

    def lap(self, stage: str) -> None:
        if self.timings is not None:
            now = time.process_time()
            self.timings[stage] = self.timings.get(stage, 0.0) + now - self.last
            self.last = now
