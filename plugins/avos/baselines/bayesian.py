"""The Bayesian state-space planner (SPEC §5, after Ye & Tsotsos): a voxel belief over where the target is.

Per episode a :class:`~avos.baselines.voxels.VoxelMap` covers the scan's camera positions plus a margin.
Each voxel has a belief weight; its probability of holding the target is the weight times how likely the
voxel is a surface (1 for an observed surface, ``surface_rate`` while unobserved, 0 once seen free: the
target lies on a surface), normalised so the whole grid sums to one. After each view:

1. the view's depth (a ``rays`` grid, plus a ``box_rays`` grid inside the target class's top box) is
   integrated into the map;
2. surfaces seen inside the target class's top box are multiplied by the likelihood ratio of its confidence
   c, ``P(c | the box is on the target) / P(c | it is not)``, measured on the store's training scans
   (:class:`SensorModel`: a box holding the target is "declarable" there);
3. surfaces seen outside the box within ``miss_range`` are multiplied by the miss factor, the chance that the
   top box lies elsewhere while the target is in view (measured there too), all of them when the class has
   no box.

The planner declares when the surfaces seen inside the top box hold at least ``declare_mass`` of the
probability; otherwise it takes the legal move whose next view, ray-cast through the current map from that
pose's known camera, sees the most probability (ties broken by the episode's generator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avos import AvosError
from avos.baselines.base import PolicyContext, legal_moves, target_confidence, target_row
from avos.baselines.voxels import Camera, VoxelMap, box_grid, pixel_grid
from avos.dataset import Scan
from avos.env.rules import DECLARE
from avos.store import FeatureStore

# a measured miss factor is kept inside these, so one scan's oddities cannot make misses certain or void
MISS_LIMITS = (0.05, 0.95)


@dataclass(eq=False)
class ScanGeometry:
    """A scan's cameras, indexed like the feature store's images (None where an image has no pose)."""

    scan: Scan
    cameras: list[Camera | None]
    world_index: np.ndarray  # store image index -> the scan's image index
    pixels: np.ndarray  # [K, 2] the view's depth ray pixels
    cast_pixels: np.ndarray  # [K', 2] the ray pixels of a candidate view's ray cast

    @classmethod
    def build(cls, scan: Scan, image_names: list[str], rays: tuple[int, int], cast_rays: tuple[int, int]):
        world_index = np.array([scan.image_index(name) for name in image_names], dtype=np.int64)
        cameras = []
        for i in world_index:
            rotation, origin = scan.rotations[i], scan.positions[i] / 1000.0
            ok = np.isfinite(rotation).all() and np.isfinite(origin).all()
            cameras.append(Camera(origin, rotation, scan.intrinsics) if ok else None)
        size = (scan.intrinsics.width, scan.intrinsics.height)
        return cls(scan, cameras, world_index, pixel_grid(*size, *rays), pixel_grid(*size, *cast_rays))

    def origins(self) -> np.ndarray:
        """[N, 3] camera centres of the posed images."""
        return np.array([c.origin for c in self.cameras if c is not None]).reshape(-1, 3)


@dataclass(frozen=True)
class SensorModel:
    """How a top box's confidence bears on where the target is.

    Attributes
    ----------
    ratios
        Float [bins]: the likelihood ratio of a confidence in each of ``bins`` equal bins of [0, 1].
    miss
        The factor of surfaces seen outside the target's top box.
    """

    ratios: np.ndarray
    miss: float

    @classmethod
    def calibrate(cls, store: FeatureStore, bins: int, miss: float | None = None) -> SensorModel:
        """Measure the model on the store's training scans (histograms with one pseudo-count per bin)."""
        cached = set(store.scan_names())
        scans = [s for s in store.splits.get("train", {}) if s in cached]
        if not scans:
            raise AvosError(
                f"{store.path}: holds none of the training scans the bayesian planner calibrates its sensor "
                "model on; run `avos cache-features` for the world's training scans too."
            )
        on, off = np.zeros(bins), np.zeros(bins)
        in_view = not_on = 0
        for name in scans:
            f = store.scan(name, verify=False)
            conf = np.asarray(f.objects[..., 3])
            has_box, declarable = np.asarray(f.objects[..., 2]) >= 0, np.asarray(f.declarable)
            cells = confidence_bin(conf, bins)
            on += np.bincount(cells[declarable], minlength=bins)
            off += np.bincount(cells[has_box & ~declarable], minlength=bins)
            seen = np.asarray(f.in_view)
            in_view, not_on = in_view + seen.sum(), not_on + (seen & ~declarable).sum()
        ratios = ((on + 1) / (on.sum() + bins)) / ((off + 1) / (off.sum() + bins))
        measured = float(np.clip(not_on / max(in_view, 1), MISS_LIMITS[0], MISS_LIMITS[1]))
        return cls(ratios=ratios, miss=measured if miss is None else miss)

    def ratio(self, confidence: float) -> float:
        """The likelihood ratio of a top box of this confidence."""
        return float(self.ratios[confidence_bin(np.array(confidence), len(self.ratios))])


def confidence_bin(confidence: np.ndarray, bins: int) -> np.ndarray:
    """The histogram bin of each confidence, computed in float32 as stored (so 0.9 is in bin 9 of 10)."""
    return np.minimum((np.asarray(confidence, np.float32) * np.float32(bins)).astype(np.int64), bins - 1)


class BayesianPolicy:
    """The voxel planner; needs the world (depth and camera poses) in the :class:`PolicyContext`."""

    name = "bayesian"

    def __init__(self, context: PolicyContext):
        if context.world is None:
            raise AvosError("the bayesian planner needs the world the store was built from (depth, camera poses); "
                            "give its folder (e.g. --world DIR).")  # fmt: skip
        self.context = context
        self.config = context.config.bayesian
        self._geometry: dict[str, ScanGeometry] = {}
        self.sensor = SensorModel.calibrate(context.store, self.config.calibration_bins, self.config.miss_factor)

    # -- episode ---------------------------------------------------------------------------------------
    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.rng = rng
        self.features = self.context.scan(info["scan"])
        self.geometry = self._scan_geometry(info["scan"])
        c = self.config
        self.map = VoxelMap.around(self.geometry.origins(), c.margin, c.vertical_extent, c.voxel_size, c.max_range)
        self.belief = np.ones(self.map.count)
        self.box_mass = 0.0
        self._observed = None  # (step, image) of the last view integrated

    def act(self, obs: dict, info: dict) -> int:
        if self.wants_to_declare(obs, info):
            return DECLARE
        here = self.features.image_index(info["image"])
        moves = legal_moves(obs)
        scores = np.array([self._view_mass(int(self.features.moves[here, a - 1])) for a in moves])
        best = moves[scores >= scores.max() * (1 - 1e-9)]
        return int(self.rng.choice(best))

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        self.observe(obs, info)
        return self.box_mass >= self.config.declare_mass

    # -- belief ----------------------------------------------------------------------------------------
    def weights(self, occupied: np.ndarray) -> np.ndarray:
        """Float [voxels]: unnormalised probability that the target is in each voxel, given the map's
        ``occupied`` voxels."""
        surface = np.where(occupied, 1.0, np.where(self.map.passes > 0, 0.0, self.config.surface_rate))
        return self.belief * surface

    def _settle(self) -> None:
        """Keep the map's surfaces and the voxel weights of this step, for its ray casts."""
        self._occupied = self.map.occupied()
        self._weights = self.weights(self._occupied)

    def observe(self, obs: dict, info: dict) -> None:
        """Integrate the current view and its evidence about the target (once per step)."""
        key = (info["step"], info["image"])
        if key == self._observed:
            return
        self._observed = key
        c = self.config
        local = self.features.image_index(info["image"])
        camera = self.geometry.cameras[local]
        if camera is None:  # an image without a pose (real AVD): nothing to place in the map
            self.box_mass = 0.0
            self._settle()
            return
        box = np.asarray(self.features.top_boxes[local, target_row(info)], dtype=np.float64)
        has_box = bool(box[0] >= 0)
        depth = self.geometry.scan.depth(int(self.geometry.world_index[local]))
        pixels = self.geometry.pixels
        ends, lengths = self._integrate(camera, depth, pixels)
        if has_box:
            inside = ((pixels >= box[:2]) & (pixels < box[2:])).all(axis=1)
            box_ends, _ = self._integrate(camera, depth, box_grid(box, c.box_rays))
            in_box = np.unique(np.concatenate([ends[inside], box_ends]))
            in_box = in_box[in_box >= 0]
            self.belief[in_box] *= self.sensor.ratio(target_confidence(obs, info))
        else:
            inside = np.zeros(len(pixels), dtype=bool)
            in_box = np.zeros(0, dtype=np.int64)
        missed = np.setdiff1d(ends[~inside & (ends >= 0) & (lengths <= c.miss_range)], in_box)
        self.belief[missed] *= self.sensor.miss
        self.belief /= self.belief.max()  # only ratios matter; this keeps long products from underflowing
        self._settle()
        self.box_mass = float(self._weights[in_box].sum() / self._weights.sum()) if has_box else 0.0

    def _integrate(self, camera: Camera, depth: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the depth rays through ``pixels``; their end voxels and lengths (metres)."""
        k = camera.intrinsics
        cols = np.clip((pixels[:, 0] * depth.shape[1] / k.width).astype(int), 0, depth.shape[1] - 1)
        rows = np.clip((pixels[:, 1] * depth.shape[0] / k.height).astype(int), 0, depth.shape[0] - 1)
        directions, stretch = camera.rays(pixels)
        lengths = depth[rows, cols].astype(np.float64) * stretch
        return self.map.integrate(camera.origin, directions, lengths), lengths

    def _view_mass(self, image: int) -> float:
        """The probability (unnormalised) that the view from store image ``image`` would see in the map of
        this step's :meth:`observe`."""
        camera = self.geometry.cameras[image]
        if camera is None:
            return 0.0
        directions, _ = camera.rays(self.geometry.cast_pixels)
        return float(self._weights[self.map.cast(camera.origin, directions, self._occupied)].sum())

    def _scan_geometry(self, scan: str) -> ScanGeometry:
        if scan not in self._geometry:
            world_scan = self.context.world.scan(scan)
            self._geometry[scan] = ScanGeometry.build(
                world_scan, self.features.image_names, self.config.rays, self.config.cast_rays
            )
        return self._geometry[scan]
