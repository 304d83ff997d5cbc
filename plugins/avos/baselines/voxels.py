"""A voxel occupancy map built from depth views, and ray casting through it (for the Bayesian planner).

Every voxel is unknown until a ray reaches it: a ray frees the voxels it crosses and marks the voxel it ends
in as a surface hit. A voxel is a surface when its hits are at least half its free passes, so one noisy ray
does not erase a wall that others keep seeing. Ray casting follows a camera's rays through the current map
up to the sensor range and stops each ray at the first surface voxel (which it sees) or at the grid's edge.

Coordinates are metres in the scan's world frame; cameras are pinhole (``p_cam = R @ p_world + t``, z
forward, depth images hold z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avos.dataset.scan import Intrinsics


def pixel_grid(width: int, height: int, across: int, down: int) -> np.ndarray:
    """Float [across * down, 2] pixel centres (u, v) of an evenly spaced ``across`` × ``down`` ray grid."""
    us = (np.arange(across) + 0.5) * width / across
    vs = (np.arange(down) + 0.5) * height / down
    u, v = np.meshgrid(us, vs)
    return np.stack([u.ravel(), v.ravel()], axis=1)


def box_grid(box: np.ndarray, count: int) -> np.ndarray:
    """Float [count², 2] pixel centres of a ``count`` × ``count`` ray grid inside ``box`` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = (float(v) for v in box[:4])
    grid = pixel_grid(1, 1, count, count)
    return np.stack([x0 + grid[:, 0] * (x1 - x0), y0 + grid[:, 1] * (y1 - y0)], axis=1)


@dataclass(frozen=True)
class Camera:
    """A posed pinhole camera: ``origin`` [3] (metres), world-to-camera ``rotation`` [3, 3], ``intrinsics``."""

    origin: np.ndarray
    rotation: np.ndarray
    intrinsics: Intrinsics

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World unit directions [K, 3] through ``pixels`` [K, 2], and each ray's length per metre of depth."""
        k = self.intrinsics
        cam = np.stack([(pixels[:, 0] - k.cx) / k.fx, (pixels[:, 1] - k.cy) / k.fy, np.ones(len(pixels))], axis=1)
        stretch = np.linalg.norm(cam, axis=1)
        return (cam / stretch[:, None]) @ self.rotation, stretch


class VoxelMap:
    """Hit and free-pass counts of a box-shaped voxel grid.

    Parameters
    ----------
    lower
        [3] the grid's lowest corner (metres).
    shape
        [3] voxels along x, y, z.
    voxel_size
        Edge of a voxel (metres).
    max_range
        How far a ray reaches (metres).
    """

    def __init__(self, lower: np.ndarray, shape: tuple[int, int, int], voxel_size: float, max_range: float):
        self.lower = np.asarray(lower, dtype=np.float64)
        self.shape = tuple(int(s) for s in shape)
        self.size = float(voxel_size)
        self.max_range = float(max_range)
        self.count = int(np.prod(self.shape))
        self.hits = np.zeros(self.count, dtype=np.int32)
        self.passes = np.zeros(self.count, dtype=np.int32)
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)
        # one sample per voxel length along a ray (a ray that only clips a voxel's corner may skip it)
        self._steps = np.arange(self.size / 2, self.max_range, self.size)

    @classmethod
    def around(cls, points: np.ndarray, margin: float, vertical: float, voxel_size: float, max_range: float):
        """A map covering ``points`` [K, 3] plus ``margin`` horizontally (x, z) and ``vertical`` in y."""
        points = points[np.isfinite(points).all(axis=1)]
        pad = np.array([margin, vertical, margin])
        lower, upper = points.min(axis=0) - pad, points.max(axis=0) + pad
        shape = np.maximum(np.ceil((upper - lower) / voxel_size).astype(int), 1)
        return cls(lower, tuple(shape), voxel_size, max_range)

    def index(self, points: np.ndarray) -> np.ndarray:
        """Flat voxel index of each point [..., 3]; -1 outside the grid."""
        cell = (points - self.lower) / self.size
        inside = ((cell >= 0) & (cell < self.shape)).all(axis=-1)
        cell = cell.astype(np.int64)
        flat = cell[..., 0] * self._strides[0] + cell[..., 1] * self._strides[1] + cell[..., 2]
        return np.where(inside, flat, -1)

    def occupied(self) -> np.ndarray:
        """Bool [count]: the voxels currently taken for surfaces."""
        return (self.hits > 0) & (2 * self.hits >= self.passes)

    def free(self) -> np.ndarray:
        """Bool [count]: voxels that rays crossed and that are not surfaces."""
        return (self.passes > 0) & ~self.occupied()

    def integrate(self, origin: np.ndarray, directions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Add rays from ``origin`` along unit ``directions`` [K, 3] that ended after ``lengths`` [K] metres.

        A length of 0 (no depth reading) adds nothing; a ray longer than the range frees voxels up to the
        range and hits nothing.

        Returns
        -------
        Int64 [K]: the voxel each ray ended in (its surface hit), -1 where it hit nothing inside the grid.
        """
        valid = lengths > 0
        # free every voxel before the one the ray ends in
        free_until = np.where(valid, np.minimum(lengths - self.size, self.max_range), 0.0)
        samples = origin + self._steps[None, :, None] * directions[:, None, :]
        crossed = self.index(samples)[self._steps[None, :] < free_until[:, None]]
        self.passes += np.bincount(crossed[crossed >= 0], minlength=self.count).astype(np.int32)
        ends = np.where(valid & (lengths <= self.max_range), self.index(origin + lengths[:, None] * directions), -1)
        self.hits += np.bincount(ends[ends >= 0], minlength=self.count).astype(np.int32)
        return ends

    def cast(self, origin: np.ndarray, directions: np.ndarray, occupied: np.ndarray) -> np.ndarray:
        """Bool [count]: the voxels that rays from ``origin`` along ``directions`` [K, 3] see, each ray up to
        and including its first ``occupied`` voxel, within the range and the grid."""
        steps = self._steps
        cells = self.index(origin + steps[None, :, None] * directions[:, None, :])
        blocked = (cells < 0) | occupied[np.maximum(cells, 0)]
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(steps))
        reach = np.arange(len(steps))[None, :] <= first[:, None]
        seen = np.zeros(self.count, dtype=bool)
        seen[cells[reach & (cells >= 0)]] = True
        return seen
