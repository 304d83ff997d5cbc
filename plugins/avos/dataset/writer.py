"""Write a scan's AVD metadata files (docs/guides/task.md, "Scans on disk"): annotations.json, image_structs.mat,
cameras.txt, names.

The synthetic world renders the images; this module writes everything else, byte for byte reproducibly,
each file atomically. Conventions (also what :mod:`avos.dataset.scan` reads back):

- world frame: x and z horizontal, y vertical pointing **up**; camera frame: x right, y down, z forward;
  ``R, t`` map world to camera (``p_cam = R @ p_world + t``), ``t`` in ``world_pos`` units.
- with these frames, turning clockwise seen from above increases the heading ``atan2(dir_z, dir_x)``.
- ``quat`` is ``R`` as ``[w, x, y, z]`` with ``w >= 0`` (COLMAP's order).
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.io
from scipy.spatial.transform import Rotation

from avos.dataset.instances import INSTANCE_IDS, INSTANCE_NAMES
from avos.fileio import write_bytes_atomic, write_json_atomic, write_text_atomic

# Move order of the ``moves`` arrays everywhere in avos (action ids 1..6 of docs/guides/task.md ("The task")).
MOVE_NAMES = ("forward", "backward", "left", "right", "rotate_ccw", "rotate_cw")
# image_structs.mat field order (docs/guides/task.md, "Scans on disk") and the JSON move each move field mirrors.
IMAGE_STRUCT_FIELDS = (
    "image_name", "t", "R", "world_pos", "direction", "quat", "scaled_world_pos", "image_id", "camera_id",
    "cluster_id", "rotate_cw", "rotate_ccw", "translate_forward", "translate_backward", "translate_right",
    "translate_left",
)  # fmt: skip
STRUCT_MOVE_FIELDS = {
    "rotate_cw": "rotate_cw",
    "rotate_ccw": "rotate_ccw",
    "translate_forward": "forward",
    "translate_backward": "backward",
    "translate_right": "right",
    "translate_left": "left",
}
# scipy's savemat puts the creation time into the 116-byte text header; a fixed one keeps files reproducible.
MAT_HEADER = b"MATLAB 5.0 MAT-file, Platform: posix, Created by: avos".ljust(116, b" ")
WORLD_UP = np.array([0.0, 1.0, 0.0])


def world_to_camera(world_pos: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera rotations [N, 3, 3] and translations [N, 3] for cameras at ``world_pos`` [N, 3].

    The camera looks along ``directions`` [N, 3] (normalised here), with its image x axis level and its
    y axis pointing down (world y is up). ``t`` is in the units of ``world_pos``.
    """
    z = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    x = np.cross(-WORLD_UP, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    rotation = np.stack([x, y, z], axis=1)  # rows are the camera axes in world coordinates
    translation = -np.einsum("nij,nj->ni", rotation, world_pos) + 0.0  # + 0.0 turns -0.0 into 0.0
    return rotation, translation


def quaternions(rotation: np.ndarray) -> np.ndarray:
    """Rotations [N, 3, 3] as quaternions [N, 4] ``[w, x, y, z]`` with ``w >= 0``."""
    xyzw = Rotation.from_matrix(rotation).as_quat(canonical=True)
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


def rotation_clusters(moves: np.ndarray) -> np.ndarray:
    """1-based cluster id per image: images joined by rotations share one (AVD's ``cluster_id``)."""
    n = len(moves)
    cluster = np.zeros(n, dtype=np.int64)
    next_id = 1
    for start in range(n):
        if cluster[start]:
            continue
        stack = [start]
        while stack:
            i = stack.pop()
            if cluster[i]:
                continue
            cluster[i] = next_id
            stack.extend(int(j) for j in moves[i, 4:6] if j >= 0 and not cluster[j])
        next_id += 1
    return cluster


def _column(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)


def image_structs_bytes(
    image_names: Sequence[str],
    moves: np.ndarray,
    world_pos_mm: np.ndarray,
    directions: np.ndarray,
    scale: float,
) -> bytes:
    """The bytes of ``image_structs.mat`` (fixed header, so equal inputs give equal bytes).

    Rows of ``world_pos_mm`` that hold NaN are written as real AVD writes unregistered images: empty ``t``,
    ``R``, ``world_pos``, ``direction``, ``quat`` and ``scaled_world_pos``.
    """
    n = len(image_names)
    known = np.isfinite(world_pos_mm).all(axis=1) & np.isfinite(directions).all(axis=1)
    world_pos = world_pos_mm / scale
    rotation = np.full((n, 3, 3), np.nan)
    translation = np.full((n, 3), np.nan)
    quat = np.full((n, 4), np.nan)
    if known.any():
        rotation[known], translation[known] = world_to_camera(world_pos[known], directions[known])
        quat[known] = quaternions(rotation[known])
    cluster = rotation_clusters(moves)
    empty = np.zeros((0, 0))
    structs = np.empty((1, n), dtype=[(field, object) for field in IMAGE_STRUCT_FIELDS])
    for i, name in enumerate(image_names):
        pose = {
            "t": _column(translation[i]),
            "R": rotation[i].copy(),
            "world_pos": _column(world_pos[i]),
            "direction": _column(directions[i]),
            "quat": _column(quat[i]),
            "scaled_world_pos": _column(world_pos[i] * scale),
        }
        if not known[i]:
            pose = dict.fromkeys(pose, empty)
        target = dict(zip(MOVE_NAMES, moves[i], strict=True))
        record = {
            "image_name": name,
            **pose,
            "image_id": np.array([[i + 1.0]]),
            "camera_id": np.array([[1.0]]),
            "cluster_id": np.array([[float(cluster[i])]]),
            **{f: image_names[target[m]] if target[m] >= 0 else "" for f, m in STRUCT_MOVE_FIELDS.items()},
        }
        structs[0, i] = tuple(record[field] for field in IMAGE_STRUCT_FIELDS)
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, {"image_structs": structs, "scale": np.array([[float(scale)]])}, oned_as="column")
    return MAT_HEADER + buffer.getvalue()[len(MAT_HEADER) :]


def cameras_text(intrinsics: Sequence[float]) -> str:
    """``cameras.txt`` in COLMAP's text format: one OPENCV camera (id 1) without distortion."""
    width, height, fx, fy, cx, cy = intrinsics
    params = " ".join(repr(float(v)) for v in (fx, fy, cx, cy, 0.0, 0.0, 0.0, 0.0))
    return (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n"
        f"1 OPENCV {int(width)} {int(height)} {params}\n"
    )


def annotations(image_names: Sequence[str], moves: np.ndarray, boxes: Sequence[np.ndarray]) -> dict:
    """The ``annotations.json`` dict: per image its boxes and the images its moves reach (``""``: none)."""
    out = {}
    for i, name in enumerate(image_names):
        entry = {"bounding_boxes": [[int(v) for v in box] for box in boxes[i]]}
        entry.update({m: image_names[j] if j >= 0 else "" for m, j in zip(MOVE_NAMES, moves[i], strict=True)})
        out[name] = entry
    return out


def _check_inputs(image_names, moves, boxes, world_pos_mm, directions, intrinsics, present_names) -> None:
    n = len(image_names)
    if len(set(image_names)) != n:
        raise ValueError("image_names must be unique")
    if moves.shape != (n, 6) or (moves < -1).any() or (moves >= n).any():
        raise ValueError(f"moves must be an int array [{n}, 6] of image indices or -1, got shape {moves.shape}")
    if len(boxes) != n or any(np.size(b) and (np.ndim(b) != 2 or np.shape(b)[1] != 6) for b in boxes):
        raise ValueError(f"boxes must be {n} int arrays [k, 6]")
    if world_pos_mm.shape != (n, 3) or directions.shape != (n, 3):
        raise ValueError(f"world_pos_mm and directions must be [{n}, 3]")
    if len(intrinsics) != 6:
        raise ValueError("intrinsics must be (W, H, fx, fy, cx, cy)")
    unknown = [name for name in present_names if name not in INSTANCE_IDS]
    if unknown:
        raise ValueError(f"unknown instance names in present_names: {unknown}")


def write_scan_metadata(
    scan_dir: str | os.PathLike,
    *,
    image_names: Sequence[str],
    moves: np.ndarray,
    boxes: Sequence[np.ndarray],
    world_pos_mm: np.ndarray,
    directions: np.ndarray,
    intrinsics: Sequence[float],
    present_names: Sequence[str],
    scale: float = 1000.0,
) -> None:
    """Write a scan's annotations.json, image_structs.mat, present_instance_names.txt and cameras.txt.

    Parameters
    ----------
    scan_dir
        The scan folder (``.../Home_001_1``); created if missing. Images are not written here.
    image_names
        The N RGB file names (``000110000010101.jpg``).
    moves
        Int [N, 6]: image index reached by forward, backward, left, right, rotate_ccw, rotate_cw; -1 = none.
    boxes
        N int arrays [k, 6] of ``[xmin, ymin, xmax, ymax, instance_id, difficulty]`` in image pixels.
    world_pos_mm
        [N, 3] camera centres in millimetres (x, y up, z); a NaN row marks an unregistered image.
    directions
        [N, 3] viewing directions (normalised when writing ``R``).
    intrinsics
        ``(W, H, fx, fy, cx, cy)`` of the written images.
    present_names
        Instance names present in the scan, written one per line in this order.
    scale
        ``world_pos * scale`` = millimetres (so the default stores ``world_pos`` in metres).

    Equal inputs give byte-identical files.
    """
    scan_dir = Path(scan_dir)
    moves = np.asarray(moves, dtype=np.int64)
    world_pos_mm = np.asarray(world_pos_mm, dtype=np.float64)
    directions = np.asarray(directions, dtype=np.float64)
    image_names = list(image_names)
    _check_inputs(image_names, moves, boxes, world_pos_mm, directions, intrinsics, present_names)
    scan_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(scan_dir / "annotations.json", annotations(image_names, moves, boxes), indent=None)
    write_bytes_atomic(
        scan_dir / "image_structs.mat",
        image_structs_bytes(image_names, moves, world_pos_mm, directions, scale),
    )
    write_text_atomic(scan_dir / "present_instance_names.txt", "".join(f"{n}\n" for n in present_names))
    write_text_atomic(scan_dir / "cameras.txt", cameras_text(intrinsics))


def write_instance_id_map(root: str | os.PathLike) -> None:
    """Write the world root's ``instance_id_map.txt``: ``background 0`` then the 33 ``name id`` lines."""
    lines = ["background 0"] + [f"{name} {i}" for i, name in enumerate(INSTANCE_NAMES, start=1)]
    write_text_atomic(Path(root) / "instance_id_map.txt", "\n".join(lines) + "\n")
