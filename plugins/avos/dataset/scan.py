"""Read and validate one AVD-format scan folder (docs/guides/task.md, "Scans on disk") into a :class:`Scan`.

Loading reads the metadata only (annotations.json, image_structs.mat, present_instance_names.txt,
cameras.txt) and checks it; images are read on demand with :meth:`Scan.rgb` and :meth:`Scan.depth`.
Every problem is an :class:`~avos.AvosError` naming the file and the image.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import scipy.io
from PIL import Image

from avos import AvosError
from avos.dataset.instances import (
    INSTANCE_IDS,
    NUM_INSTANCES,
    SCENE_TYPES,
    depth_name,
    group_of,
    scan_name_of_image,
)
from avos.dataset.writer import MOVE_NAMES

RGB_DIR, DEPTH_DIR = "jpg_rgb", "high_res_depth"
IMAGE_NAME = re.compile(r"[0-2]\d{14}\.jpg")
ROTATIONS_PER_TURN = 12  # rotations step 30°
MAX_DIFFICULTY = 5


class Intrinsics(NamedTuple):
    """Pinhole camera intrinsics in pixels of the stored images."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def scaled_to(self, width: int, height: int) -> Intrinsics:
        """The same camera for images resized to ``width`` × ``height``."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy)


# Used when a scan has no cameras.txt: typical real AVD values at 1920×1080 (HFOV ≈ 84°), scaled to the
# scan's image size.
DEFAULT_INTRINSICS = Intrinsics(1920, 1080, 1070.0, 1070.0, 959.5, 539.5)
# COLMAP camera models: where fx, fy, cx, cy sit in the parameter list (SIMPLE_* share one focal length).
COLMAP_FOCAL_CENTRE = {
    "SIMPLE_PINHOLE": (0, 0, 1, 2),
    "SIMPLE_RADIAL": (0, 0, 1, 2),
    "RADIAL": (0, 0, 1, 2),
    "PINHOLE": (0, 1, 2, 3),
    "OPENCV": (0, 1, 2, 3),
    "FULL_OPENCV": (0, 1, 2, 3),
}


@dataclass(eq=False)
class Scan:
    """One AVD scan: its pose graph, camera poses, ground-truth boxes and image files.

    Attributes
    ----------
    path
        The scan folder; ``name`` is its name (``Home_001_1``), ``scene_type`` Home, Office or Gen.
    image_names
        The N RGB file names, sorted; image index ``i`` everywhere means ``image_names[i]``.
    moves
        Int32 [N, 6]: the image reached by forward, backward, left, right, rotate_ccw, rotate_cw
        (:data:`~avos.dataset.writer.MOVE_NAMES`, actions 1..6); -1 where the move is impossible.
    positions
        [N, 3] camera centres in millimetres (x, y vertical, z); NaN for images without a camera pose.
    directions, headings
        [N, 3] viewing directions and [N] headings ``atan2(dir_z, dir_x)`` in radians (NaN when unknown).
    rotations, translations
        [N, 3, 3] and [N, 3] (mm): world-to-camera ``p_cam = R @ p_world + t``; NaN when unknown.
    boxes
        N int32 arrays [k, 6]: ``[xmin, ymin, xmax, ymax, instance_id, difficulty]`` in image pixels.
    has_box
        Bool [N, 34]: ``has_box[i, j]`` when image i holds a ground-truth box of instance j (column 0 unused).
    intrinsics
        The camera (from cameras.txt, else :data:`DEFAULT_INTRINSICS` scaled to the image size).
    present_names
        Instance names listed in present_instance_names.txt.
    scale
        image_structs.mat's ``scale`` (its ``world_pos`` times ``scale`` is millimetres).
    """

    path: Path
    name: str
    scene_type: str
    image_names: list[str]
    moves: np.ndarray
    positions: np.ndarray
    directions: np.ndarray
    headings: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    boxes: list[np.ndarray]
    has_box: np.ndarray
    intrinsics: Intrinsics
    present_names: tuple[str, ...]
    scale: float

    def __post_init__(self) -> None:
        self._index = {name: i for i, name in enumerate(self.image_names)}

    def __len__(self) -> int:
        return len(self.image_names)

    @property
    def present_ids(self) -> tuple[int, ...]:
        """Ids of the instances in present_instance_names.txt, in file order."""
        return tuple(INSTANCE_IDS[n] for n in self.present_names)

    def image_index(self, name: str) -> int:
        """The index of the RGB image ``name`` (``000110000010101.jpg``; the ``.jpg`` may be left out)."""
        index = self._index.get(name if name.endswith(".jpg") else name + ".jpg")
        if index is None:
            raise AvosError(f"{self.path / 'annotations.json'} has no image {name!r}: check the image name.")
        return index

    def rgb_path(self, i: int) -> Path:
        """The colour JPEG of image ``i``."""
        return self.path / RGB_DIR / self.image_names[i]

    def depth_path(self, i: int) -> Path:
        """The 16-bit depth PNG of image ``i``."""
        return self.path / DEPTH_DIR / depth_name(self.image_names[i])

    def rgb(self, i: int) -> np.ndarray:
        """Image ``i`` as uint8 RGB [H, W, 3]."""
        bgr = cv2.imread(str(self.rgb_path(i)), cv2.IMREAD_COLOR)
        if bgr is None:
            raise AvosError(f"{self.rgb_path(i)} cannot be read as an image: regenerate or re-download the scan.")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def depth(self, i: int) -> np.ndarray:
        """Depth of image ``i`` in metres, float32 [H, W]; 0 where the sensor had no reading."""
        raw = cv2.imread(str(self.depth_path(i)), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
            raise AvosError(f"{self.depth_path(i)} is not a 16-bit single-channel PNG: regenerate the scan.")
        return raw.astype(np.float32) / 1000.0

    def in_view(self, i: int, target_id: int) -> bool:
        """Whether image ``i`` holds a ground-truth box of any member of ``target_id``'s look-alike group."""
        return bool(self.has_box[i, sorted(group_of(target_id))].any())


def load_scan(scan_dir: str | os.PathLike) -> Scan:
    """Read and validate the AVD scan folder ``scan_dir`` (metadata only; images load on demand).

    Raises
    ------
    AvosError
        Naming the file and the image, for: missing or malformed metadata files, image names that do
        not belong to the folder, dangling move pointers, a ``rotate_cw`` cycle that is not 12 long,
        malformed boxes, missing JPEG or depth files.
    """
    path = Path(scan_dir)
    if not path.is_dir():
        raise AvosError(f"{path} is not a folder: give an AVD scan folder such as .../Home_001_1.")
    annotations = _read_annotations(path / "annotations.json")
    names = sorted(annotations)
    _check_names(path, names)
    moves = _moves(path / "annotations.json", annotations, names)
    _check_rotation_cycles(path / "annotations.json", names, moves)
    _check_files_exist(path, names)
    intrinsics = _intrinsics(path, names[0])
    boxes = _boxes(path / "annotations.json", annotations, names, intrinsics)
    has_box = np.zeros((len(names), NUM_INSTANCES + 1), dtype=bool)
    for i, b in enumerate(boxes):
        has_box[i, b[:, 4]] = True
    poses = _poses(path / "image_structs.mat", names)
    return Scan(
        path=path,
        name=path.name,
        scene_type=SCENE_TYPES[int(names[0][0])],
        image_names=names,
        moves=moves,
        **poses,
        boxes=boxes,
        has_box=has_box,
        intrinsics=intrinsics,
        present_names=_present_names(path / "present_instance_names.txt"),
    )


def _read_annotations(file: Path) -> dict:
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise AvosError(f"{file} is missing: this folder is not an AVD scan.") from None
    try:
        annotations = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AvosError(
            f"{file} is truncated or malformed ({exc.msg} at line {exc.lineno} column {exc.colno}): "
            "regenerate or re-download the scan."
        ) from None
    if not isinstance(annotations, dict) or not annotations:
        raise AvosError(f"{file} must be a non-empty object keyed by image name: regenerate the scan.")
    for name, entry in annotations.items():
        if not isinstance(entry, dict):
            raise AvosError(f"{file}: the entry of image {name} is not an object: regenerate the scan.")
        for key in ("bounding_boxes", *MOVE_NAMES):
            if key not in entry:
                raise AvosError(f"{file}: image {name} has no {key!r} entry: regenerate the scan.")
    return annotations


def _check_names(path: Path, names: list[str]) -> None:
    for name in names:
        if not IMAGE_NAME.fullmatch(name):
            raise AvosError(f"{path / 'annotations.json'}: image name {name!r} is not an AVD name (15 digits + .jpg).")
    for name in names:
        if scan_name_of_image(name) != path.name:
            raise AvosError(
                f"{path / 'annotations.json'}: image {name} belongs to scan {scan_name_of_image(name)}, "
                f"not to folder {path.name}: rename the folder or fix the image names."
            )


def _moves(file: Path, annotations: dict, names: list[str]) -> np.ndarray:
    index = {name: i for i, name in enumerate(names)}
    index[""] = -1
    moves = np.empty((len(names), len(MOVE_NAMES)), dtype=np.int32)
    for i, name in enumerate(names):
        entry = annotations[name]
        for j, move in enumerate(MOVE_NAMES):
            target = index.get(entry[move]) if isinstance(entry[move], str) else None
            if target is None:
                raise AvosError(
                    f"{file}: image {name} has a dangling {move!r} pointer {entry[move]!r} "
                    "(no such image in the file): regenerate the scan."
                )
            moves[i, j] = target
    return moves


def _check_rotation_cycles(file: Path, names: list[str], moves: np.ndarray) -> None:
    cw = moves[:, MOVE_NAMES.index("rotate_cw")]
    if (cw < 0).any():
        name = names[int(np.argmax(cw < 0))]
        raise AvosError(f"{file}: image {name} has no 'rotate_cw' move (rotations always exist in AVD).")
    start = np.arange(len(names))
    at = start
    for step in range(1, ROTATIONS_PER_TURN + 1):
        at = cw[at]
        wrong = (at == start) if step < ROTATIONS_PER_TURN else (at != start)
        if wrong.any():
            name = names[int(np.argmax(wrong))]
            got = f"after {step} steps" if step < ROTATIONS_PER_TURN else "not after 12 steps"
            raise AvosError(
                f"{file}: following 'rotate_cw' from image {name} returns to it {got}; "
                f"a full turn must be exactly {ROTATIONS_PER_TURN} rotations."
            )


def _listing(folder: Path) -> set[str]:
    try:
        return set(os.listdir(folder))
    except FileNotFoundError:
        raise AvosError(f"{folder} is missing: the scan's images are incomplete.") from None


def _check_files_exist(path: Path, names: list[str]) -> None:
    # One directory listing per folder instead of a stat per image keeps this fast for 2300 images.
    for folder, file_of in ((RGB_DIR, str), (DEPTH_DIR, depth_name)):
        present = _listing(path / folder)
        for name in names:
            if file_of(name) not in present:
                raise AvosError(f"{path / folder / file_of(name)} (image {name}) is missing: regenerate the scan.")


def _intrinsics(path: Path, first_image: str) -> Intrinsics:
    file = path / "cameras.txt"
    if not file.exists():
        with Image.open(path / RGB_DIR / first_image) as image:
            return DEFAULT_INTRINSICS.scaled_to(*image.size)
    for line_no, line in enumerate(file.read_text(encoding="utf-8").splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            model, width, height, params = (
                fields[1],
                int(fields[2]),
                int(fields[3]),
                [float(v) for v in fields[4:]],
            )
            ifx, ify, icx, icy = COLMAP_FOCAL_CENTRE[model]
            return Intrinsics(width, height, params[ifx], params[ify], params[icx], params[icy])
        except (IndexError, KeyError, ValueError):
            raise AvosError(
                f"{file} line {line_no} is not a COLMAP camera 'id MODEL W H params...' "
                f"(models: {', '.join(COLMAP_FOCAL_CENTRE)})."
            ) from None
    raise AvosError(f"{file} lists no camera: add a line 'id OPENCV W H fx fy cx cy k1 k2 p1 p2' or remove it.")


def _boxes(file: Path, annotations: dict, names: list[str], intrinsics: Intrinsics) -> list[np.ndarray]:
    raws = [annotations[name]["bounding_boxes"] for name in names]
    for name, raw in zip(names, raws, strict=True):
        if not isinstance(raw, list) or not all(
            isinstance(box, list) and len(box) == 6 and all(type(v) is int for v in box) for box in raw
        ):
            raise AvosError(f"{file}: image {name} has malformed bounding_boxes {raw!r}: each must be 6 integers.")
    # Check all boxes of the scan at once: one array, one vectorised test.
    flat = np.array([box for raw in raws for box in raw], dtype=np.int64).reshape(-1, 6)
    xmin, ymin, xmax, ymax, ids, difficulty = flat.T
    bad = (
        (xmin >= xmax)
        | (ymin >= ymax)
        | (xmin < 0)
        | (ymin < 0)
        | (xmax > intrinsics.width)
        | (ymax > intrinsics.height)
        | (ids < 1)
        | (ids > NUM_INSTANCES)
        | (difficulty < 1)
        | (difficulty > MAX_DIFFICULTY)
    )
    ends = np.cumsum([len(raw) for raw in raws])
    if bad.any():
        row = int(np.argmax(bad))
        name = names[int(np.searchsorted(ends, row, side="right"))]
        raise AvosError(
            f"{file}: image {name} has a malformed box {flat[row].tolist()} (need 0 <= xmin < xmax <= "
            f"{intrinsics.width}, 0 <= ymin < ymax <= {intrinsics.height}, id 1..{NUM_INSTANCES}, "
            f"difficulty 1..{MAX_DIFFICULTY})."
        )
    return np.split(flat.astype(np.int32), ends[:-1])


def _vector(value: np.ndarray, size: int) -> np.ndarray:
    """A field of image_structs.mat as a flat float vector, or NaN when real AVD left it empty."""
    value = np.asarray(value, dtype=np.float64)
    return value.reshape(size) if value.size == size else np.full(size, np.nan)


def _poses(file: Path, names: list[str]) -> dict[str, np.ndarray | float]:
    if not file.is_file():
        raise AvosError(f"{file} is missing: regenerate or re-download the scan.")
    try:
        mat = scipy.io.loadmat(file, variable_names=("image_structs", "scale"), squeeze_me=True)
        structs, scale = np.atleast_1d(mat["image_structs"]), float(mat["scale"])
        records = zip(
            structs["image_name"], structs["world_pos"], structs["direction"], structs["R"], structs["t"],
            strict=True,
        )  # fmt: skip
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise AvosError(f"{file} is not an AVD image_structs.mat ({exc}): regenerate the scan.") from None
    index = {name: i for i, name in enumerate(names)}
    n = len(names)
    positions, directions = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    rotations, translations = np.full((n, 3, 3), np.nan), np.full((n, 3), np.nan)
    for name, world_pos, direction, rotation, translation in records:
        i = index.get(str(name))
        if i is None:
            continue  # an image without annotations is not part of the pose graph
        rotations[i] = _vector(rotation, 9).reshape(3, 3)
        translations[i] = _vector(translation, 3) * scale
        if np.isfinite(rotations[i]).all() and np.isfinite(translations[i]).all():
            positions[i] = _vector(world_pos, 3) * scale
            directions[i] = _vector(direction, 3)
    headings = np.arctan2(directions[:, 2], directions[:, 0])
    return dict(
        positions=positions,
        directions=directions,
        headings=headings,
        rotations=rotations,
        translations=translations,
        scale=scale,
    )


def _present_names(file: Path) -> tuple[str, ...]:
    try:
        lines = file.read_text(encoding="utf-8").split()
    except FileNotFoundError:
        raise AvosError(f"{file} is missing: regenerate or re-download the scan.") from None
    unknown = [n for n in lines if n not in INSTANCE_IDS]
    if unknown:
        raise AvosError(f"{file} names unknown instances {unknown}: use the 33 AVD instance names.")
    return tuple(lines)
