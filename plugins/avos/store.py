"""The feature store: what ``avos cache-features`` computes once per image, for the env to index.

Layout (one store = one proposal type)::

    STORE/store.json            {"schema_version", "proposals", "embedding_model", "splits", ...}
    STORE/<scan>/manifest.json  schema version, settings, checksums, shapes, image names, present instances
    STORE/<scan>/<array>.npy    the arrays below, memory-mapped on open

Arrays of a scan (N images, C = 33 classes, D embedding width):

``objects``     float32 [N, C, 4]  per class: centre x / W, centre y / H, size w·h/(W·H), confidence;
                                   a class with no proposal has -1, -1, -1, 0 (docs/guides/task.md, "What the
                                   agent observes")
``top_boxes``   float32 [N, C, 4]  that proposal's box (xmin, ymin, xmax, ymax) in image pixels, -1 if none
``view``        float16 [N, D]     embedding of the whole image
``crop_index``  int32   [N, C]     row of ``crops`` holding the class's top-box crop embedding, -1 if none
``crops``       float16 [M, D]     embeddings of the distinct top-box crops
``declarable``  bool    [N, C]     the class's top box has IoU > 0.3 with a GT box of the class's group
``in_view``     bool    [N, C]     the image holds a GT box of a member of the class's group (classifier-free)
``moves``       int32   [N, 6]     pose graph: forward, backward, left, right, rotate_ccw, rotate_cw (-1 blocked)
``positions``   float32 [N, 2]     camera centre on the floor (x, z) in metres
``headings``    float32 [N]        heading in radians, atan2(dir_z, dir_x)
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_NAMES, target_rows
from avos.dataset.splits import check_disjoint
from avos.fileio import atomic_path, write_json_atomic

SCHEMA_VERSION = 2  # 2: manifests list the scan's present instances (``present_instances``)
ARRAY_DTYPES: dict[str, str] = {
    "objects": "float32",
    "top_boxes": "float32",
    "view": "float16",
    "crop_index": "int32",
    "crops": "float16",
    "declarable": "bool",
    "in_view": "bool",
    "moves": "int32",
    "positions": "float32",
    "headings": "float32",
}
RERUN = "run `avos cache-features` again"


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 22), b""):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass
class ScanFeatures:
    """One scan's features, memory-mapped: the arrays of the module docstring, and ``present_names``, the
    instances the scan holds (its ``present_instance_names.txt``): the objects a task may target."""

    scan: str
    path: Path
    manifest: dict
    image_names: list[str]
    objects: np.ndarray
    top_boxes: np.ndarray
    view: np.ndarray
    crop_index: np.ndarray
    crops: np.ndarray
    declarable: np.ndarray
    in_view: np.ndarray
    moves: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    present_names: list[str]

    @property
    def num_images(self) -> int:
        return len(self.image_names)

    def target_rows(self) -> np.ndarray:
        """Int64 class rows a task may target: :func:`avos.dataset.instances.target_rows` of the scan."""
        return target_rows(self.present_names, self.in_view)

    def image_index(self, name: str) -> int:
        """Index of an image by its RGB file name (with or without ``.jpg``)."""
        if not hasattr(self, "_index"):
            self._index = {n: i for i, n in enumerate(self.image_names)}
            self._index.update({n.removesuffix(".jpg"): i for i, n in enumerate(self.image_names)})
        try:
            return self._index[name]
        except KeyError:
            raise AvosError(f"{self.path}: no image named {name!r} in scan {self.scan}.") from None


def write_scan_features(
    scan_dir: str | Path,
    scan: str,
    image_names: list[str],
    arrays: dict[str, np.ndarray],
    settings: dict,
    present_names: Sequence[str] | None = None,
) -> None:
    """Write one scan's features atomically: the folder appears whole, with its manifest, or not at all.

    Parameters
    ----------
    scan_dir
        ``STORE/<scan>``; replaced if it exists.
    scan
        The scan's name.
    image_names
        RGB file names in array order.
    arrays
        Every array of :data:`ARRAY_DTYPES`; cast to the listed dtype.
    settings
        What the features depend on (proposal method, embedding model, classifier checksum, source
        checksum, ...): a store is only reused when these match.
    present_names
        The instances the scan holds (its ``present_instance_names.txt``); ``None``, for stores made up by
        hand: the instances whose class is in view somewhere (``arrays["in_view"]``).
    """
    if present_names is None:
        present_names = [INSTANCE_NAMES[row] for row in np.flatnonzero(np.asarray(arrays["in_view"]).any(0))]
    missing = sorted(set(ARRAY_DTYPES) - set(arrays))
    if missing:
        raise ValueError(f"write_scan_features: missing arrays {missing}")
    with atomic_path(scan_dir) as tmp:
        tmp.mkdir()
        entries = {}
        for name, dtype in ARRAY_DTYPES.items():
            arr = np.ascontiguousarray(arrays[name], dtype=dtype)
            np.save(tmp / f"{name}.npy", arr)
            entries[name] = {
                "shape": list(arr.shape),
                "dtype": dtype,
                "sha256": file_sha256(tmp / f"{name}.npy"),
            }
        manifest = {
            "schema_version": SCHEMA_VERSION,
            "scan": scan,
            "settings": settings,
            "image_names": list(image_names),
            "arrays": entries,
            "present_instances": list(present_names),
        }
        write_json_atomic(tmp / "manifest.json", manifest)


def read_manifest(scan_dir: str | Path) -> dict:
    """A scan folder's manifest, or an :class:`AvosError` saying to re-run cache-features."""
    path = Path(scan_dir) / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise AvosError(f"{path}: missing, so this scan's features are incomplete; {RERUN}.") from None
    except json.JSONDecodeError:
        raise AvosError(f"{path}: truncated or not JSON; {RERUN}.") from None
    if manifest.get("schema_version") != SCHEMA_VERSION:
        raise AvosError(
            f"{path}: feature-store schema version {manifest.get('schema_version')} is not "
            f"{SCHEMA_VERSION}, the version this avos reads; {RERUN}."
        )
    return manifest


def check_settings(manifest: dict, expected: dict, where: str | Path) -> None:
    """Refuse a store built with other settings than ``expected`` (only the keys given are compared)."""
    for key, want in expected.items():
        have = manifest.get("settings", {}).get(key)
        if have != want:
            raise AvosError(f"{where}: the store was built with {key}={have!r}, not {want!r}; {RERUN}.")


def verify_scan_features(scan_dir: str | Path) -> bool:
    """True when every array matches its manifest checksum (a full read: for resume and checks)."""
    try:
        manifest = read_manifest(scan_dir)
    except AvosError:
        return False
    return _arrays_match(Path(scan_dir), manifest)


def _arrays_match(scan_dir: Path, manifest: dict) -> bool:
    for name, entry in manifest["arrays"].items():
        path = scan_dir / f"{name}.npy"
        if not path.is_file() or file_sha256(path) != entry["sha256"]:
            return False
    return True


def upgrade_scan_features(scan_dir: str | Path, expected: dict, present_names: Sequence[str]) -> bool:
    """Bring a complete schema-1 scan folder to the current schema without recomputing its arrays.

    Schema 2 only adds the scan's present instances to the manifest, so a schema-1 folder built with the
    ``expected`` settings whose arrays verify gets them written in (atomically).

    Returns
    -------
    bool
        Whether the folder was upgraded (``False``: not a verified schema-1 folder with these settings).
    """
    path = Path(scan_dir) / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    if manifest.get("schema_version") != 1:
        return False
    try:
        check_settings(manifest, expected, path)
    except AvosError:
        return False
    if not _arrays_match(Path(scan_dir), manifest):
        return False
    write_json_atomic(path, manifest | {"schema_version": SCHEMA_VERSION, "present_instances": list(present_names)})
    return True


def open_scan_features(scan_dir: str | Path, expected: dict | None = None, verify: bool = True) -> ScanFeatures:
    """Open one scan's features memory-mapped.

    Parameters
    ----------
    scan_dir
        ``STORE/<scan>``.
    expected
        Settings the caller needs (e.g. ``{"proposals": "gt"}``); a mismatch is refused.
    verify
        Check each array's SHA-256 against the manifest, so a corrupted file is never read as garbage.
    """
    scan_dir = Path(scan_dir)
    manifest = read_manifest(scan_dir)
    if expected:
        check_settings(manifest, expected, scan_dir / "manifest.json")
    arrays = {}
    for name, entry in manifest["arrays"].items():
        path = scan_dir / f"{name}.npy"
        if verify and (not path.is_file() or file_sha256(path) != entry["sha256"]):
            raise AvosError(f"{path}: truncated or corrupted (checksum differs from the manifest); {RERUN}.")
        try:
            arr = np.load(path, mmap_mode="r")
        except (OSError, ValueError):
            raise AvosError(f"{path}: truncated or unreadable; {RERUN}.") from None
        if list(arr.shape) != entry["shape"] or str(arr.dtype) != entry["dtype"]:
            raise AvosError(f"{path}: shape or dtype differs from the manifest; {RERUN}.")
        arrays[name] = arr
    return ScanFeatures(
        scan=manifest["scan"],
        path=scan_dir,
        manifest=manifest,
        image_names=manifest["image_names"],
        present_names=manifest["present_instances"],
        **arrays,
    )


@dataclass
class FeatureStore:
    """A whole store: its description (``store.json``) and its scans, opened lazily."""

    path: Path
    info: dict

    @property
    def proposals(self) -> str:
        return self.info["proposals"]

    @property
    def splits(self) -> dict[str, dict[str, str]]:
        """Split name → {scan: difficulty}, as in the world's ``splits.json`` (disjoint: checked on opening)."""
        return self.info["splits"]

    def scan_names(self) -> list[str]:
        return sorted(p.name for p in self.path.iterdir() if (p / "manifest.json").is_file())

    def features_sha256(self, scans: Sequence[str]) -> str:
        """SHA-256 of the scans' array checksums (their manifests'): equal in two stores holding the same features
        of these scans, whatever else the stores hold."""
        digest = hashlib.sha256()
        for scan in scans:
            arrays = read_manifest(self.path / scan)["arrays"]
            digest.update(json.dumps([scan, {name: entry["sha256"] for name, entry in arrays.items()}]).encode())
        return digest.hexdigest()

    def scan(self, name: str, verify: bool = True) -> ScanFeatures:
        if not (self.path / name).is_dir():
            raise AvosError(f"{self.path}: no scan {name!r} in this store; {RERUN} for it.")
        return open_scan_features(self.path / name, {"proposals": self.proposals}, verify=verify)


def write_store_info(store_dir: str | Path, info: dict) -> None:
    """Write ``store.json`` (must hold ``proposals`` and ``splits``) with the schema version."""
    write_json_atomic(Path(store_dir) / "store.json", {"schema_version": SCHEMA_VERSION, **info})


def open_store(store_dir: str | Path, proposals: str | None = None) -> FeatureStore:
    """Open a feature store folder; refuse one of another schema version or proposal type, or whose splits share a
    scan (:func:`avos.dataset.splits.check_disjoint`)."""
    store_dir = Path(store_dir)
    path = store_dir / "store.json"
    if not path.is_file():
        raise AvosError(f"{store_dir}: not a feature store (no store.json); {RERUN} with --out {store_dir}.")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError:
        raise AvosError(f"{path}: truncated or not JSON; {RERUN}.") from None
    if info.get("schema_version") != SCHEMA_VERSION:
        raise AvosError(f"{path}: schema version {info.get('schema_version')} is not {SCHEMA_VERSION}; {RERUN}.")
    if proposals is not None and info.get("proposals") != proposals:
        raise AvosError(f"{path}: built with proposals={info.get('proposals')!r}, not {proposals!r}; {RERUN}.")
    check_disjoint(info.get("splits", {}), path)
    return FeatureStore(path=store_dir, info=info)
