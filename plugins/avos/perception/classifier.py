"""The instance classifier: a small CNN scoring every proposal with 33 confidences (docs/guides/task.md, "What the agent
observes").

It sees each proposal as a 32×32 crop, normalised by the crop's own mean and spread (so lighting changes
matter less), and outputs 34 logits: background (index 0) and the 33 instances. Confidences are the
softmax over all 34 with the background column dropped, so a proposal on a wall has low confidence for
every instance. About 4 M multiply-adds per crop: 300 proposals of an image in ~30 ms on one core.

Training is in :mod:`avos.perception.training`; this module is what ``cache-features`` needs at run time.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from avos import AvosError
from avos.dataset.instances import NUM_INSTANCES
from avos.fileio import atomic_path
from avos.perception.embedding import crop_resize
from avos.store import file_sha256

CROP_SIZE = 32
NUM_OUTPUTS = NUM_INSTANCES + 1  # background + 33
FORMAT = "avos-instance-classifier-1"


def _block(cin: int, cout: int) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]


class InstanceNet(nn.Module):
    """32×32 RGB crop → 34 logits: four conv blocks (16, 32, 64, 128 channels), pooling, one linear layer."""

    def __init__(self, width: int = 16):
        super().__init__()
        w = width
        self.features = nn.Sequential(
            *_block(3, w),
            nn.MaxPool2d(2),  # 16×16
            *_block(w, 2 * w),
            nn.MaxPool2d(2),  # 8×8
            *_block(2 * w, 4 * w),
            nn.MaxPool2d(2),  # 4×4
            *_block(4 * w, 8 * w),
            nn.AdaptiveAvgPool2d(1),
        )
        self.head = nn.Sequential(nn.Flatten(), nn.Dropout(0.2), nn.Linear(8 * w, NUM_OUTPUTS))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


def normalise_crops(crops: np.ndarray) -> torch.Tensor:
    """uint8 ``[n, s, s, 3]`` → float ``[n, 3, s, s]``, each crop scaled to zero mean, unit spread."""
    x = torch.from_numpy(np.ascontiguousarray(crops)).permute(0, 3, 1, 2).float()
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    std = x.std(dim=(1, 2, 3), keepdim=True)
    return (x - mean) / (std + 8.0)  # +8 (of 255) keeps flat crops from blowing up noise


def inference_net(net: InstanceNet) -> nn.Module:
    """The net for scoring: batch norm folded into the convolutions, channels-last (3× faster on CPU)."""
    layers, modules = [], list(copy.deepcopy(net).eval().features)
    while modules:
        module = modules.pop(0)
        if isinstance(module, nn.Conv2d) and modules and isinstance(modules[0], nn.BatchNorm2d):
            module = fuse_conv_bn_eval(module, modules.pop(0))
        layers.append(module)
    fused = nn.Sequential(*layers, copy.deepcopy(net.head)).eval()
    return fused.to(memory_format=torch.channels_last)


@dataclass
class InstanceClassifier:
    """A trained classifier and where it came from."""

    net: InstanceNet
    meta: dict = field(default_factory=dict)
    sha256: str = ""

    def __post_init__(self) -> None:
        self._scorer = inference_net(self.net)

    def score_crops(self, crops: np.ndarray, batch: int = 512) -> np.ndarray:
        """Confidences ``[n, 33]`` (column i is instance id i + 1) for uint8 crops ``[n, 32, 32, 3]``."""
        out = np.zeros((len(crops), NUM_INSTANCES), np.float32)
        with torch.inference_mode():
            for start in range(0, len(crops), batch):
                x = normalise_crops(crops[start : start + batch]).contiguous(memory_format=torch.channels_last)
                logits = self._scorer(x)
                out[start : start + batch] = torch.softmax(logits, dim=1)[:, 1:].numpy()
        return out

    def score(self, rgb: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """Confidences ``[k, 33]`` of the xyxy pixel ``boxes`` of a uint8 ``[H, W, 3]`` image."""
        if len(boxes) == 0:
            return np.zeros((0, NUM_INSTANCES), np.float32)
        return self.score_crops(crop_resize(rgb, boxes, CROP_SIZE))


def save_classifier(path: str | Path, net: InstanceNet, meta: dict) -> None:
    """Write the classifier (weights and metadata) atomically to ``path``."""
    with atomic_path(path) as tmp:
        torch.save({"format": FORMAT, "state_dict": net.state_dict(), "meta": meta}, tmp)


def load_classifier(path: str | Path) -> InstanceClassifier:
    """Load a classifier written by ``avos train-classifier``; its file checksum goes into store settings."""
    path = Path(path)
    if not path.is_file():
        raise AvosError(f"{path}: classifier file not found; train one with `avos train-classifier`.")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # torch raises many types for a bad file; all mean the same to a user
        raise AvosError(f"{path}: not a readable classifier file; train one with `avos train-classifier`.") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise AvosError(f"{path}: not an avos instance classifier ({FORMAT}); train one with `avos train-classifier`.")
    net = InstanceNet(width=blob["meta"].get("width", 16))
    net.load_state_dict(blob["state_dict"])
    net.eval()
    return InstanceClassifier(net=net, meta=blob["meta"], sha256=file_sha256(path))
