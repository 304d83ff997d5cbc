"""A world: an AVD root folder with ``instance_id_map.txt``, scan folders, splits and product images."""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, PAPER_SPLITS, group_matrix, target_rows
from avos.dataset.scan import Scan, load_scan
from avos.dataset.splits import SPLIT_NAMES, TEST_SPLITS, VALIDATION, check_disjoint

SCAN_FOLDER = re.compile(r"(Home|Office|Gen)_\d{3}_\d")
DIFFICULTIES = ("simple", "medium", "hard")


@dataclass(eq=False)
class World:
    """An AVD-format world (real AVD or ``avos make-world`` output).

    Attributes
    ----------
    root
        The root folder.
    instance_ids
        ``instance_id_map.txt`` as name → id (``background`` 0 included when the file lists it).
    scan_names
        The scan folders present (holding annotations.json), sorted.
    splits
        ``{"train": {scan: difficulty}, "validation": {...}, "test_arrangement": {...}, "test_apartment": {...}}``
        from the root's ``splits.json`` (disjoint; ``validation`` empty when the file has none), else the paper's
        split of real AVD (training scans have difficulty ``""`` there; no validation scans).
    products
        Instance name → its sorted product images (``products/<name>/*.png``); empty without that folder.
    """

    root: Path
    instance_ids: dict[str, int]
    scan_names: tuple[str, ...]
    splits: dict[str, dict[str, str]]
    products: dict[str, list[Path]]
    _scans: dict[str, Scan] = field(default_factory=dict, repr=False)

    def require_scans(self) -> tuple[str, ...]:
        """The scan names; an :class:`AvosError` when the world holds no complete scan folder."""
        if not self.scan_names:
            raise AvosError(f"{self.root}: no scan folders (Home_001_1/annotations.json, ...); check the path.")
        return self.scan_names

    def scan(self, name: str) -> Scan:
        """The scan ``name`` (loaded and validated on first use, then kept)."""
        if name not in self.scan_names:
            raise AvosError(f"{self.root} has no scan {name!r}: it holds {', '.join(self.scan_names) or 'none'}.")
        if name not in self._scans:
            self._scans[name] = load_scan(self.root / name)
        return self._scans[name]

    def test_scans(self) -> list[str]:
        """The scans of the test splits that this world holds: the new arrangements, then the new apartments."""
        return [scan for split in TEST_SPLITS for scan in self.split(split)]

    def split(self, split: str) -> list[str]:
        """The scans of ``split`` (train, validation, test_arrangement or test_apartment) that this world holds."""
        if split not in SPLIT_NAMES:
            raise AvosError(f"unknown split {split!r}: use one of {', '.join(SPLIT_NAMES)}.")
        return [s for s in self.splits.get(split, {}) if s in self.scan_names]

    def scan_in_view(self, scan: str) -> tuple[list[str], np.ndarray]:
        """A scan's image names and bool [n, 33]: a ground-truth box of the class's group is in the image."""
        s = self.scan(scan)
        members = group_matrix()[1:, :]  # [33, 34]: class row -> the ids that count as it
        return list(s.image_names), (s.has_box.astype(np.int32) @ members.T.astype(np.int32)) > 0

    def scan_targets(self, scan: str, in_view: np.ndarray) -> np.ndarray:
        """The class rows a task in ``scan`` may target: its present instances in view somewhere (``in_view``
        from :meth:`scan_in_view`)."""
        return target_rows(self.scan(scan).present_names, in_view)

    def difficulty(self, scan: str) -> str:
        """The scan's difficulty (simple, medium, hard) from the splits; ``""`` when they give none."""
        for members in self.splits.values():
            if scan in members:
                return members[scan]
        return ""


def open_world(root: str | os.PathLike) -> World:
    """Open the AVD root folder ``root`` (reads the instance map, lists scans, splits and product images).

    Raises
    ------
    AvosError
        If ``root`` has no ``instance_id_map.txt``, or it, ``splits.json`` or ``products/`` is malformed.
    """
    root = Path(root)
    id_map = root / "instance_id_map.txt"
    if not id_map.is_file():
        raise AvosError(
            f"{root} is not an AVD-format world: no instance_id_map.txt; give the dataset's root folder "
            "or make one with `avos make-world`."
        )
    instance_ids = _read_instance_map(id_map)
    scan_names = tuple(
        sorted(d.name for d in root.iterdir() if SCAN_FOLDER.fullmatch(d.name) and (d / "annotations.json").is_file())
    )
    splits_file = root / "splits.json"
    splits = _read_splits(splits_file, scan_names) if splits_file.exists() else PAPER_SPLITS
    return World(root, instance_ids, scan_names, splits, _products(root / "products"))


def _read_instance_map(file: Path) -> dict[str, int]:
    ids = {}
    for line_no, line in enumerate(file.read_text(encoding="utf-8").splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 2 or not fields[1].isdigit():
            raise AvosError(f"{file} line {line_no} is {line!r}, not 'name id'.")
        ids[fields[0]] = int(fields[1])
    wrong = [f"{n} {ids.get(n)}" for n, i in INSTANCE_IDS.items() if ids.get(n) != i]
    if wrong:
        raise AvosError(
            f"{file} disagrees with AVD's instance ids (has {', '.join(wrong[:3])}...): use AVD's instance_id_map.txt."
        )
    return ids


def _read_splits(file: Path, scan_names: tuple[str, ...]) -> dict[str, dict[str, str]]:
    try:
        splits = json.loads(file.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise AvosError(f"{file} is malformed JSON ({exc.msg} at line {exc.lineno}): regenerate it.") from None
    required = [name for name in SPLIT_NAMES if name != VALIDATION]
    if not isinstance(splits, dict) or not set(required) <= set(splits) or not set(splits) <= set(SPLIT_NAMES):
        raise AvosError(f"{file} must be an object with the keys {', '.join(required)} (and optionally {VALIDATION}).")
    for split, members in splits.items():
        if not isinstance(members, dict):
            raise AvosError(f"{file}: {split!r} must map scan names to simple|medium|hard.")
        for scan, difficulty in members.items():
            if difficulty not in DIFFICULTIES:
                raise AvosError(f"{file}: {split}.{scan} has difficulty {difficulty!r}, not simple|medium|hard.")
            if scan not in scan_names:
                raise AvosError(f"{file}: {split} names scan {scan!r}, which is not in {file.parent}.")
    check_disjoint(splits, file)
    return {split: dict(splits.get(split, {})) for split in SPLIT_NAMES}


def _products(folder: Path) -> dict[str, list[Path]]:
    if not folder.is_dir():
        return {}
    products = {}
    for instance in sorted(folder.iterdir()):
        if not instance.is_dir():
            continue
        if instance.name not in INSTANCE_IDS:
            raise AvosError(f"{instance} is not named after one of the 33 AVD instances: rename or remove it.")
        products[instance.name] = sorted(instance.glob("*.png"))
    return products
