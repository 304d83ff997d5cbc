"""Object proposals by name: ``gt``, ``selective-search`` and ``file`` (docs/guides/task.md, "What the agent observes").

Every method gives float32 boxes ``[k, 4]`` (xmin, ymin, xmax, ymax) in pixels of the full-size image.

The ``file`` format, for users who ran their own region proposal network or detector:

- JSON: ``{"<rgb image name>": [[xmin, ymin, xmax, ymax], ...], ...}``; an optional fifth number per box
  (a score) is ignored.
- NPZ: one array per image, keyed by the RGB image name, shape ``[k, 4]`` or ``[k, 5]``.

Image names are AVD file names (``000110000010101.jpg``; the ``.jpg`` may be left out). They are unique across
scans, so one file can hold the proposals of a whole world. Every image of a scan must be listed (an empty
list is fine), so that a missing image is an error rather than an image silently without proposals.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from avos import AvosError

METHODS = ("gt", "selective-search", "file")
MAX_BOXES = 300
# Selective search runs on a copy at 5/12 of the image's width, at most 200 px wide: ~0.1 s per image instead
# of seconds at full size. On the small synthetic world (480×270 → 200×112) it finds 15% of the ground-truth
# boxes at IoU > 0.5, as the paper's RPN does on AVD; the tiny world's 256-px images are searched at 107 px.
SEARCH_SCALE = 5 / 12
SEARCH_WIDTH = 200

# A proposer maps (image name, RGB image or None, GT boxes [k, 6]) to boxes [k, 4].
Proposer = Callable[[str, "np.ndarray | None", np.ndarray], np.ndarray]


def gt_proposals(gt_boxes: np.ndarray) -> np.ndarray:
    """The image's ground-truth boxes as proposals (``gt_boxes`` is ``[k, 6]``: xyxy, id, difficulty)."""
    return np.asarray(gt_boxes, dtype=np.float32).reshape(-1, 6)[:, :4].copy()


def selective_search(rgb: np.ndarray, max_boxes: int = MAX_BOXES, width: int | None = None) -> np.ndarray:
    """Class-agnostic proposals from OpenCV's selective search (fast mode) on a downscaled copy.

    OpenCV ranks its boxes with the C library's ``rand()``, so its order changes from call to call. The set
    of boxes is deterministic, so they are re-ranked here: boxes found by more of the fast mode's strategies
    first, then smaller boxes first (low in the merge hierarchy, as OpenCV's own ranking prefers), then by
    position. The same image always gives the same boxes in the same order.

    Parameters
    ----------
    rgb
        ``[H, W, 3]`` uint8 image.
    max_boxes
        Keep at most this many boxes.
    width
        Width of the copy the search runs on (default :func:`search_width`); boxes are scaled back.
    """
    height_full, width_full = rgb.shape[:2]
    width = width or search_width(width_full)
    scale = width_full / width
    height = max(1, round(height_full / scale))
    small = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    search = cv2.ximgproc.segmentation.createSelectiveSearchSegmentation()
    search.setBaseImage(cv2.cvtColor(small, cv2.COLOR_RGB2BGR))
    search.switchToSelectiveSearchFast()
    rects = search.process()  # x, y, w, h
    if len(rects) == 0:
        return np.zeros((0, 4), np.float32)
    unique, counts = np.unique(rects.reshape(-1, 4), axis=0, return_counts=True)
    area = unique[:, 2] * unique[:, 3]
    order = np.lexsort((unique[:, 1], unique[:, 0], area, -counts))[:max_boxes]
    x, y, w, h = unique[order].T.astype(np.float32)
    boxes = np.stack([x, y, x + w, y + h], axis=1) * np.float32(scale)
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, width_full)
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, height_full)
    return boxes


def search_width(image_width: int) -> int:
    """Width of the downscaled copy selective search runs on, for images ``image_width`` pixels wide."""
    return min(SEARCH_WIDTH, round(image_width * SEARCH_SCALE))


def load_proposal_file(path: str | Path) -> dict[str, np.ndarray]:
    """Read a proposals file (module docstring) into image name (without ``.jpg``) → float32 ``[k, 4]``."""
    path = Path(path)
    if not path.is_file():
        raise AvosError(f"{path}: proposals file not found; pass --proposals-file with a JSON or NPZ file.")
    if path.suffix.lower() == ".npz":
        with np.load(path) as data:
            raw = {name: data[name] for name in data.files}
    elif path.suffix.lower() == ".json":
        try:
            raw = json.loads(path.read_text())
        except json.JSONDecodeError:
            raise AvosError(f"{path}: not valid JSON; see the format in `avos cache-features --help`.") from None
        if not isinstance(raw, dict):
            raise AvosError(f"{path}: expected an object keyed by image name, got {type(raw).__name__}.")
    else:
        raise AvosError(f"{path}: proposals file must end in .json or .npz.")
    boxes = {}
    for name, value in raw.items():
        arr = np.asarray(value, dtype=np.float32)
        if arr.size == 0:
            arr = arr.reshape(0, 4)
        if arr.ndim != 2 or arr.shape[1] not in (4, 5):
            raise AvosError(f"{path}: image {name!r} has boxes of shape {arr.shape}; expected [k, 4] or [k, 5].")
        boxes[name.removesuffix(".jpg")] = arr[:, :4].copy()
    return boxes


def make_proposer(method: str, proposals_file: str | Path | None = None) -> Proposer:
    """The proposal function for a method name of :data:`METHODS`.

    Parameters
    ----------
    method
        ``gt``, ``selective-search`` or ``file``.
    proposals_file
        The file of per-image boxes, for ``file`` only.
    """
    if method not in METHODS:
        raise AvosError(f"--proposals {method!r}: unknown; use one of {', '.join(METHODS)}.")
    if method == "gt":
        return lambda name, rgb, gt: gt_proposals(gt)
    if method == "selective-search":
        return lambda name, rgb, gt: selective_search(rgb)
    if proposals_file is None:
        raise AvosError("--proposals file needs --proposals-file PATH (a JSON or NPZ file of per-image boxes).")
    table = load_proposal_file(proposals_file)

    def from_file(name: str, rgb: np.ndarray | None, gt: np.ndarray) -> np.ndarray:
        try:
            return table[name.removesuffix(".jpg")]
        except KeyError:
            raise AvosError(
                f"{proposals_file}: no proposals for image {name!r}; add it (an empty list is fine)."
            ) from None

    return from_file


def needs_image(method: str) -> bool:
    """Whether a method looks at the pixels (so the image must be decoded before proposing)."""
    return method == "selective-search"


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix ``[len(a), len(b)]`` of xyxy boxes."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    ix = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = ix * iy
    area_a = (a[:, 2] - a[:, 0]).clip(0) * (a[:, 3] - a[:, 1]).clip(0)
    area_b = (b[:, 2] - b[:, 0]).clip(0) * (b[:, 3] - b[:, 1]).clip(0)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def proposal_recall(proposals: list[np.ndarray], gt_boxes: list[np.ndarray], iou: float = 0.5) -> float:
    """Share of ground-truth boxes with a proposal of IoU > ``iou`` (the paper's 15% for its RPN)."""
    hit = total = 0
    for props, gt in zip(proposals, gt_boxes, strict=True):
        gt = np.asarray(gt).reshape(-1, 6)
        total += len(gt)
        if len(gt) and len(props):
            hit += int((box_iou(gt[:, :4], props).max(axis=1) > iou).sum())
    return hit / total if total else float("nan")
