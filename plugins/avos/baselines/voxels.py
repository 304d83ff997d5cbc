"""A voxel occupancy map built from depth views, and ray casting through it (for the Bayesian planner).

Every voxel is unknown until a ray reaches it: a ray frees the voxels it crosses and marks the voxel it ends
in as a surface hit. A voxel is a surface when its hits are at least half its free passes, so one noisy ray
does not erase a wall that others keep seeing. Ray casting follows a camera's rays through the current map
up to the sensor range and stops each ray at the first surface voxel (which it sees) or at the grid's edge.

What a view adds to the map (its :class:`RayTrace`) and the voxels a candidate view's rays sample, in order
(its :class:`CastFootprint`), depend only on the grid, the camera and its depth image: the planner computes
them once per scan and then updates, and casts through, the voxels concerned only.

Coordinates are metres in the scan's world frame; cameras are pinhole (``p_cam = R @ p_world + t``, z
forward, depth images hold z).
"""

from __future__ import annotations

from collections.abc import Sequence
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

    def depth_rays(self, depth: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World unit directions [K, 3] through ``pixels`` [K, 2] and their lengths (metres) in ``depth``
        [H, W] (read at the nearest depth pixel; 0 where the sensor had no reading)."""
        k = self.intrinsics
        cols = np.clip((pixels[:, 0] * depth.shape[1] / k.width).astype(int), 0, depth.shape[1] - 1)
        rows = np.clip((pixels[:, 1] * depth.shape[0] / k.height).astype(int), 0, depth.shape[0] - 1)
        directions, stretch = self.rays(pixels)
        return directions, depth[rows, cols].astype(np.float64) * stretch


@dataclass(frozen=True)
class RayTrace:
    """What integrating one view's depth rays adds to a map (see :meth:`VoxelMap.trace`).

    Attributes
    ----------
    ends
        Int [K]: the voxel each ray ended in (its surface hit), -1 where it hit nothing inside the grid.
    lengths
        Float [K]: each ray's length (metres; 0: no reading).
    crossed, crossings
        The voxels the rays freed (sorted, distinct) and how many ray samples crossed each.
    hit, hit_counts
        The voxels the rays ended in (sorted, distinct) and how many rays ended in each.
    touched
        The voxels whose counts the view changes: ``crossed`` and ``hit`` (sorted, distinct).
    """

    ends: np.ndarray
    lengths: np.ndarray
    crossed: np.ndarray
    crossings: np.ndarray
    hit: np.ndarray
    hit_counts: np.ndarray
    touched: np.ndarray


@dataclass(frozen=True)
class CastFootprint:
    """The voxels a candidate view's rays sample, nearest first, before any surface stops them (see
    :meth:`VoxelMap.footprint`): the samples' voxels are ``voxels[inverse]``.

    Attributes
    ----------
    voxels
        The distinct voxels sampled (sorted; -1 among them where a ray leaves the grid).
    inverse
        Unsigned int [K, S]: the position in ``voxels`` of each ray's samples.
    """

    voxels: np.ndarray
    inverse: np.ndarray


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

    def empty(self) -> VoxelMap:
        """A map of the same grid with no rays in it."""
        return VoxelMap(self.lower, self.shape, self.size, self.max_range)

    def index(self, points: np.ndarray) -> np.ndarray:
        """Flat voxel index of each point [..., 3]; -1 outside the grid."""
        cell = (points - self.lower) / self.size
        inside = ((cell >= 0) & (cell < self.shape)).all(axis=-1)
        cell = cell.astype(np.int64)
        flat = cell[..., 0] * self._strides[0] + cell[..., 1] * self._strides[1] + cell[..., 2]
        return np.where(inside, flat, -1)

    def samples(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Int64 [K, S]: the voxel of each of the ``S`` samples (one per voxel length, up to the range) along
        rays from ``origin`` along unit ``directions`` [K, 3]; -1 outside the grid."""
        return self.index(origin + self._steps[None, :, None] * directions[:, None, :])

    def occupied(self, voxels: np.ndarray | None = None) -> np.ndarray:
        """Bool [count] (or one per index of ``voxels``): the voxels currently taken for surfaces."""
        hits, passes = (self.hits, self.passes) if voxels is None else (self.hits[voxels], self.passes[voxels])
        return (hits > 0) & (2 * hits >= passes)

    def free(self) -> np.ndarray:
        """Bool [count]: voxels that rays crossed and that are not surfaces."""
        return (self.passes > 0) & ~self.occupied()

    def _crossings(self, origin: np.ndarray, directions: np.ndarray, lengths: np.ndarray):
        """The voxels (with repeats) the rays free and the voxel each ends in (-1: none), see :meth:`integrate`."""
        valid = lengths > 0
        # free every voxel before the one the ray ends in
        free_until = np.where(valid, np.minimum(lengths - self.size, self.max_range), 0.0)
        crossed = self.samples(origin, directions)[self._steps[None, :] < free_until[:, None]]
        ends = np.where(valid & (lengths <= self.max_range), self.index(origin + lengths[:, None] * directions), -1)
        return crossed[crossed >= 0], ends

    def integrate(self, origin: np.ndarray, directions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Add rays from ``origin`` along unit ``directions`` [K, 3] that ended after ``lengths`` [K] metres.

        A length of 0 (no depth reading) adds nothing; a ray longer than the range frees voxels up to the
        range and hits nothing.

        Returns
        -------
        Int64 [K]: the voxel each ray ended in (its surface hit), -1 where it hit nothing inside the grid.
        """
        crossed, ends = self._crossings(origin, directions, lengths)
        self.passes += np.bincount(crossed, minlength=self.count).astype(np.int32)
        self.hits += np.bincount(ends[ends >= 0], minlength=self.count).astype(np.int32)
        return ends

    def trace(self, origin: np.ndarray, directions: np.ndarray, lengths: np.ndarray) -> RayTrace:
        """What :meth:`integrate` of these rays would add, without adding it (:meth:`add` does)."""
        crossed, ends = self._crossings(origin, directions, lengths)
        crossed, crossings = np.unique(crossed, return_counts=True)
        hit, hit_counts = np.unique(ends[ends >= 0], return_counts=True)
        small = np.int32  # a grid has far fewer than 2**31 voxels; this halves what a scan's traces hold
        return RayTrace(
            ends=ends.astype(small),
            lengths=lengths,
            crossed=crossed.astype(small),
            crossings=crossings.astype(small),
            hit=hit.astype(small),
            hit_counts=hit_counts.astype(small),
            touched=np.union1d(crossed, hit).astype(small),
        )

    def add(self, trace: RayTrace) -> None:
        """Add a view's rays traced by :meth:`trace` (the same counts as :meth:`integrate`)."""
        self.passes[trace.crossed] += trace.crossings
        self.hits[trace.hit] += trace.hit_counts

    def cast(self, origin: np.ndarray, directions: np.ndarray, occupied: np.ndarray) -> np.ndarray:
        """Bool [count]: the voxels that rays from ``origin`` along ``directions`` [K, 3] see, each ray up to
        and including its first ``occupied`` voxel, within the range and the grid."""
        cells = self.samples(origin, directions)
        seen = np.zeros(self.count, dtype=bool)
        seen[cells[sighted(cells, occupied)]] = True
        return seen

    def footprint(self, origin: np.ndarray, directions: np.ndarray) -> CastFootprint:
        """The samples of rays from ``origin`` along ``directions`` [K, 3], for :func:`cast_masses`."""
        cells = self.samples(origin, directions)
        voxels, inverse = np.unique(cells, return_inverse=True)
        inverse = inverse.reshape(cells.shape).astype(np.min_scalar_type(len(voxels)))
        return CastFootprint(voxels.astype(np.int32), inverse)


def sighted(cells: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Bool [..., S]: which samples ``cells`` [..., S] (voxel indices along rays, -1 outside the grid) a ray
    sees: those up to and including its first ``occupied`` voxel, before it leaves the grid."""
    blocked = (cells < 0) | occupied[np.maximum(cells, 0)]
    first = np.where(blocked.any(axis=-1), blocked.argmax(axis=-1), cells.shape[-1])
    return (np.arange(cells.shape[-1]) <= first[..., None]) & (cells >= 0)


def cast_masses(footprints: Sequence[CastFootprint], occupied: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Float [len(footprints)]: the sum of ``weights`` over the voxels each footprint's rays see through the
    map whose surfaces are ``occupied`` (each voxel counted once per footprint), all footprints at once.

    The same as ``weights[map.cast(...)].sum()`` per candidate view, in one pass over the footprints' samples.
    """
    if not footprints:
        return np.zeros(0)
    sizes = np.array([len(f.voxels) for f in footprints], dtype=np.int64)
    starts = np.cumsum(sizes) - sizes
    voxels = np.concatenate([f.voxels for f in footprints])
    inverse = np.stack([f.inverse for f in footprints]) + starts[:, None, None]
    seen = np.zeros(len(voxels), dtype=bool)
    seen[inverse[sighted(voxels[inverse], occupied)]] = True
    owner = np.repeat(np.arange(len(footprints)), sizes)  # the footprint of each entry of `voxels`
    return np.bincount(owner[seen], weights=weights[voxels[seen]], minlength=len(footprints))
