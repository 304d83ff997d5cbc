"""Train the instance classifier on product images only, and measure it on in-scene ground-truth crops.

As in the paper, the classifier never sees an in-scene object during training: its positives are product
images (``products/<name>/*.png``, BigBIRD-style, on a plain background), heavily augmented so that they
transfer to the scenes: cut out from their background, partly cropped (occlusion), pasted onto patches of
training-scan images, boxed with jitter, shrunk to a random resolution, colour-jittered, blurred and noised.
The background class is patches of training-scan images that touch no ground-truth box.

Everything is seeded; the same inputs and seed give the same classifier file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, group_matrix
from avos.dataset.world import World
from avos.perception.classifier import (
    CROP_SIZE,
    InstanceClassifier,
    InstanceNet,
    load_classifier,
    normalise_crops,
    save_classifier,
)
from avos.perception.embedding import crop_resize
from avos.perception.proposals import box_iou

PRODUCT_SIDE = 64  # product views are stored this big (longest side) for fast compositing
PATCH_SIDE = 64


@dataclass
class ProductView:
    """One product image, cut out: RGB ``[h, w, 3]`` and a float mask ``[h, w]`` (1 = object)."""

    instance_id: int
    rgb: np.ndarray
    mask: np.ndarray


def list_products(folder: str | Path) -> dict[int, list[Path]]:
    """Instance id → its product images, from ``folder/<instance name>/*.png``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise AvosError(f"{folder}: products folder not found; give the folder of <instance name>/*.png images.")
    found = {}
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        if sub.name not in INSTANCE_IDS:
            raise AvosError(f"{sub}: not named after one of the 33 AVD instances; rename or remove it.")
        images = sorted(sub.glob("*.png"))
        if images:
            found[INSTANCE_IDS[sub.name]] = images
    if not found:
        raise AvosError(f"{folder}: no product images (<instance name>/*.png); make a world or add them.")
    return found


def cut_out(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Object and mask from a product image: its alpha channel, else pixels unlike the border colour."""
    if image.shape[2] == 4:
        rgb, mask = image[..., :3], image[..., 3].astype(np.float32) / 255.0
    else:
        rgb = image
        border = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]]).astype(np.float32)
        colour = np.median(border, axis=0)
        spread = np.median(np.abs(border - colour).sum(axis=1))  # 0 for a rendered, noise-free background
        distance = np.abs(image.astype(np.float32) - colour).sum(axis=2)
        mask = (distance > 4 + 3 * spread).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        mask = mask.astype(np.float32)
    ys, xs = np.nonzero(mask > 0.5)
    if len(ys) == 0:
        return rgb, np.ones(rgb.shape[:2], np.float32)
    top, bottom, left, right = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    return rgb[top:bottom, left:right], mask[top:bottom, left:right]


def load_product_views(products: dict[int, list[Path]]) -> list[ProductView]:
    """Read, cut out and shrink every product image (longest side :data:`PRODUCT_SIDE`)."""
    views = []
    for instance_id, paths in products.items():
        for path in paths:
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if image is None or image.ndim != 3:
                raise AvosError(f"{path}: not a colour PNG; regenerate the product images.")
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA if image.shape[2] == 4 else cv2.COLOR_BGR2RGB)
            rgb, mask = cut_out(image)
            scale = PRODUCT_SIDE / max(rgb.shape[:2])
            size = (max(2, round(rgb.shape[1] * scale)), max(2, round(rgb.shape[0] * scale)))
            views.append(
                ProductView(
                    instance_id,
                    cv2.resize(rgb, size, interpolation=cv2.INTER_AREA),
                    cv2.resize(mask, size, interpolation=cv2.INTER_AREA),
                )
            )
    return views


def background_patches(
    world: World, scans: list[str], count: int, rng: np.random.Generator, images_per_scan: int = 40
) -> np.ndarray:
    """``count`` patches uint8 ``[count, 64, 64, 3]`` of training-scan images that touch no ground-truth box.

    Patch sides are 4–40% of the image width with aspect ratios 1:2.5 to 2.5:1, like proposals.
    """
    candidates = [(s, i) for s in scans for i in range(len(world.scan(s)))]
    if not candidates:
        raise AvosError(f"{world.root}: no training scans to cut background patches from; check splits.json.")
    picks = rng.choice(len(candidates), size=min(len(candidates), images_per_scan * len(scans)), replace=False)
    per_image = int(np.ceil(count / len(picks)))
    patches = []
    for k in picks:
        scan_name, index = candidates[k]
        scan = world.scan(scan_name)
        rgb = scan.rgb(index)
        height, width = rgb.shape[:2]
        gt = scan.boxes[index][:, :4]
        boxes = []
        for _ in range(per_image * 20):  # rejection sampling; most tries miss every box
            side = rng.uniform(0.04, 0.4) * width
            aspect = np.exp(rng.uniform(-0.9, 0.9))
            w, h = min(side * aspect, width - 1), min(side / aspect, height - 1)
            x0, y0 = rng.uniform(0, width - w), rng.uniform(0, height - h)
            box = np.array([x0, y0, x0 + w, y0 + h])
            if len(gt) == 0 or box_iou(box, gt).max() == 0:
                boxes.append(box)
                if len(boxes) == per_image:
                    break
        if boxes:
            patches.append(crop_resize(rgb, np.array(boxes), PATCH_SIDE))
    patches = np.concatenate(patches)
    return patches[rng.permutation(len(patches))[:count]]


def _jitter_colour(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Lighting and sensor: brightness, contrast, colour cast, saturation, blur, noise (float 0..255)."""
    img = img * rng.uniform(0.55, 1.45) * rng.uniform(0.85, 1.15, 3)
    mean = img.mean()
    img = (img - mean) * rng.uniform(0.6, 1.4) + mean
    grey = img.mean(axis=2, keepdims=True)
    img = grey + (img - grey) * rng.uniform(0.6, 1.4)
    if rng.random() < 0.5:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 1.2))
    img = img + rng.normal(0, rng.uniform(0, 8), img.shape)
    return np.clip(img, 0, 255)


def _shrink(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Down to a random resolution (the object seen from afar) and back up to the crop size."""
    side = int(rng.integers(10, 48))
    h, w = img.shape[:2]
    scale = side / max(h, w)
    small = cv2.resize(img, (max(2, round(w * scale)), max(2, round(h * scale))), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (CROP_SIZE, CROP_SIZE), interpolation=cv2.INTER_LINEAR)


def synth_positive(view: ProductView, patches: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One augmented training crop of a product (uint8 ``[32, 32, 3]``)."""
    rgb, mask = view.rgb.astype(np.float32), view.mask
    h, w = mask.shape
    if rng.random() < 0.5:  # occlusion: keep a random part of the object (the visible part is the GT box)
        ch, cw = max(2, round(h * rng.uniform(0.5, 1.0))), max(2, round(w * rng.uniform(0.5, 1.0)))
        top, left = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
        rgb, mask = rgb[top : top + ch, left : left + cw], mask[top : top + ch, left : left + cw]
        h, w = ch, cw
    if rng.random() < 0.5:  # squash or stretch a little (perspective)
        w = max(2, round(w * np.exp(rng.uniform(-0.25, 0.25))))
        rgb, mask = cv2.resize(rgb, (w, h)), cv2.resize(mask, (w, h))
    # the box around the object: loose or tight by up to ~15% per side, as GT boxes and proposals are
    pad = rng.uniform(-0.08, 0.15, 4) * np.array([w, h, w, h])
    left, top, right, bottom = (np.round(pad).astype(int)).tolist()
    canvas_w, canvas_h = w + max(left, 0) + max(right, 0), h + max(top, 0) + max(bottom, 0)
    canvas = cv2.resize(patches[rng.integers(len(patches))], (canvas_w, canvas_h)).astype(np.float32)
    ox, oy = max(left, 0), max(top, 0)
    m = mask[..., None]
    canvas[oy : oy + h, ox : ox + w] = canvas[oy : oy + h, ox : ox + w] * (1 - m) + rgb * m
    crop = canvas[max(-top, 0) : canvas_h - max(-bottom, 0), max(-left, 0) : canvas_w - max(-right, 0)]
    return _jitter_colour(_shrink(crop, rng), rng).astype(np.uint8)


def synth_background(patches: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One augmented background crop (a random part of a scene patch)."""
    patch = patches[rng.integers(len(patches))]
    side = int(rng.integers(24, PATCH_SIDE + 1))
    top, left = rng.integers(0, PATCH_SIDE - side + 1, 2)
    crop = patch[top : top + side, left : left + side].astype(np.float32)
    return _jitter_colour(_shrink(crop, rng), rng).astype(np.uint8)


def make_training_set(
    views: list[ProductView],
    patches: np.ndarray,
    samples: int,
    rng: np.random.Generator,
    background_share: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``samples`` crops ``[n, 32, 32, 3]`` and labels ``[n]`` (0 background, else instance id)."""
    by_id: dict[int, list[ProductView]] = {}
    for view in views:
        by_id.setdefault(view.instance_id, []).append(view)
    ids = sorted(by_id)
    crops = np.empty((samples, CROP_SIZE, CROP_SIZE, 3), np.uint8)
    labels = np.empty(samples, np.int64)
    for n in range(samples):
        if rng.random() < background_share:
            crops[n], labels[n] = synth_background(patches, rng), 0
        else:
            instance_id = ids[rng.integers(len(ids))]
            options = by_id[instance_id]
            crops[n], labels[n] = (
                synth_positive(options[rng.integers(len(options))], patches, rng),
                instance_id,
            )
    return crops, labels


def train_classifier(
    products: str | Path,
    world: World,
    out: str | Path,
    seed: int = 0,
    samples: int = 30000,
    epochs: int = 8,
    background_share: float = 0.25,
    width: int = 16,
    report: Callable[[str, int, int], None] | None = None,
) -> InstanceClassifier:
    """Train the instance classifier and write it to ``out``.

    Parameters
    ----------
    products
        Folder of ``<instance name>/*.png`` product images.
    world
        Where the background patches come from (its ``train`` split only).
    out
        The classifier file to write.
    seed
        Fixes the augmentation, the initialisation and the batch order.
    samples, epochs
        Size of the synthetic training set and passes over it (a fresh set is drawn every 4 epochs).
    background_share
        Share of background crops in the training set.
    width
        Channels of the first convolution (the net has 1×, 2×, 4×, 8× this).
    report
        Called with (stage, done, total) for progress bars.
    """
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    views = load_product_views(list_products(products))
    train_scans = world.split("train")
    if not train_scans:
        raise AvosError(f"{world.root}: the train split holds no scans; background patches need them.")
    patches = background_patches(world, train_scans, 4000, rng)
    net = InstanceNet(width=width)
    optimiser = torch.optim.AdamW(net.parameters(), lr=3e-3, weight_decay=1e-4)
    steps_per_epoch = int(np.ceil(samples / 128))
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, 3e-3, total_steps=epochs * steps_per_epoch)
    loss_fn = nn.CrossEntropyLoss(label_smoothing=0.05)
    for epoch in range(epochs):
        if epoch % 4 == 0:
            crops, labels = make_training_set(views, patches, samples, rng, background_share)
            inputs, targets = normalise_crops(crops), torch.from_numpy(labels)
        net.train()
        order = torch.from_numpy(rng.permutation(samples))
        for step in range(steps_per_epoch):
            batch = order[step * 128 : (step + 1) * 128]
            optimiser.zero_grad()
            loss_fn(net(inputs[batch]), targets[batch]).backward()
            optimiser.step()
            schedule.step()
        if report:
            report("train", epoch + 1, epochs)
    meta = {
        "width": width,
        "seed": seed,
        "samples": samples,
        "epochs": epochs,
        "background_share": background_share,
        "instances": sorted({v.instance_id for v in views}),
        "product_images": len(views),
        "train_scans": train_scans,
    }
    net.eval()
    save_classifier(out, net, meta)
    return load_classifier(out)  # read back, so the checksum is the file's


def gt_crop_accuracy(
    classifier: InstanceClassifier, world: World, scans: list[str], max_images: int | None = None
) -> dict[str, dict[str, float]]:
    """Top-1 accuracy of the classifier on the ground-truth boxes of ``scans`` (argmax over the 33).

    Returns ``{"1": {"n": .., "top1": .., "group_top1": ..}, ..., "<=3": ..., "all": ...}`` by difficulty;
    ``group_top1`` counts a look-alike of the right instance as right (how search success is scored).
    """
    groups = group_matrix()
    truth, guess, difficulty = [], [], []
    for name in scans:
        scan = world.scan(name)
        indices = np.arange(len(scan))
        if max_images is not None and len(indices) > max_images:
            indices = np.linspace(0, len(scan) - 1, max_images).round().astype(int)
        for i in indices:
            gt = scan.boxes[i]
            if len(gt) == 0:
                continue
            scores = classifier.score(scan.rgb(i), gt[:, :4].astype(np.float32))
            truth.append(gt[:, 4])
            guess.append(scores.argmax(axis=1) + 1)
            difficulty.append(gt[:, 5])
    if not truth:
        raise AvosError(f"{world.root}: scans {scans} hold no ground-truth boxes to measure accuracy on.")
    truth, guess, difficulty = np.concatenate(truth), np.concatenate(guess), np.concatenate(difficulty)
    out = {}
    for key, keep in (
        *((str(d), difficulty == d) for d in range(1, 6)),
        ("<=3", difficulty <= 3),
        ("all", np.ones_like(truth, bool)),
    ):
        n = int(keep.sum())
        out[key] = {
            "n": n,
            "top1": float((truth[keep] == guess[keep]).mean()) if n else float("nan"),
            "group_top1": float(groups[truth[keep], guess[keep]].mean()) if n else float("nan"),
        }
    return out
