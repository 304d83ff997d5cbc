"""The Bayesian state-space planner (docs/guides/task.md, "Baselines and evaluations"; after Ye & Tsotsos): a voxel
belief over where the target is.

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

What each pose's view adds to the map and the voxels its candidate-view rays sample are computed once per
scan, at their first use (:class:`ScanFootprints`); a step then updates the counts, surfaces and weights of
the voxels in view only and ray-casts all candidate poses at once (:func:`~avos.baselines.voxels.cast_masses`).
:mod:`avos.baselines.bayesian_reference` keeps the former whole-grid implementation as the reference of
``avos bench bayesian``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avos import AvosError
from avos.baselines.base import BayesianConfig, PolicyContext, legal_moves, target_confidence, target_row
from avos.baselines.voxels import Camera, CastFootprint, RayTrace, VoxelMap, box_grid, cast_masses, pixel_grid
from avos.dataset import Scan
from avos.env.rules import DECLARE
from avos.store import FeatureStore

# a measured miss factor is kept inside these, so one scan's oddities cannot make misses certain or void
MISS_LIMITS = (0.05, 0.95)
NO_VOXELS = np.zeros(0, dtype=np.int64)


@dataclass(eq=False)
class ScanGeometry:
    """A scan's cameras, indexed like the feature store's images (None where an image has no pose), and the
    voxel grid its episodes' maps cover."""

    scan: Scan
    cameras: list[Camera | None]
    world_index: np.ndarray  # store image index -> the scan's image index
    pixels: np.ndarray  # [K, 2] the view's depth ray pixels
    cast_pixels: np.ndarray  # [K', 2] the ray pixels of a candidate view's ray cast
    grid: VoxelMap  # an empty map of the scan's grid

    @classmethod
    def build(cls, scan: Scan, image_names: list[str], config: BayesianConfig) -> ScanGeometry:
        """The geometry of ``scan`` for the store's ``image_names``, under the planner's ``config``."""
        world_index = np.array([scan.image_index(name) for name in image_names], dtype=np.int64)
        cameras = []
        for i in world_index:
            rotation, origin = scan.rotations[i], scan.positions[i] / 1000.0
            ok = np.isfinite(rotation).all() and np.isfinite(origin).all()
            cameras.append(Camera(origin, rotation, scan.intrinsics) if ok else None)
        origins = np.array([c.origin for c in cameras if c is not None]).reshape(-1, 3)
        c = config
        grid = VoxelMap.around(origins, c.margin, c.vertical_extent, c.voxel_size, c.max_range)
        size = (scan.intrinsics.width, scan.intrinsics.height)
        return cls(scan, cameras, world_index, pixel_grid(*size, *c.rays), pixel_grid(*size, *c.cast_rays), grid)

    def depth(self, image: int) -> np.ndarray:
        """The depth image (metres) of store image ``image``."""
        return self.scan.depth(int(self.world_index[image]))


class ScanFootprints:
    """Per posed image of a scan, computed at first use and kept: what its view adds to the map (the ``rays``
    grid), the voxels its candidate-view rays sample, and what the rays inside each of its top boxes add.

    Parameters
    ----------
    geometry
        The scan's cameras and grid.
    box_rays
        Rays across and down a top box.
    """

    def __init__(self, geometry: ScanGeometry, box_rays: int):
        self.geometry, self.box_rays = geometry, box_rays
        self._views: dict[int, RayTrace] = {}
        self._casts: dict[int, CastFootprint] = {}
        self._boxes: dict[tuple, RayTrace] = {}

    def view(self, image: int) -> RayTrace:
        """What the view of posed store image ``image`` adds to the map."""
        if image not in self._views:
            self._views[image] = self._trace(image, self.geometry.pixels)
        return self._views[image]

    def box(self, image: int, box: np.ndarray) -> RayTrace:
        """What the ``box_rays`` × ``box_rays`` rays inside ``box`` (x0, y0, x1, y1) of posed ``image`` add."""
        key = (image, *np.asarray(box, dtype=np.float64).tolist())
        if key not in self._boxes:
            self._boxes[key] = self._trace(image, box_grid(np.asarray(box, dtype=np.float64), self.box_rays))
        return self._boxes[key]

    def cast(self, image: int) -> CastFootprint | None:
        """The voxels the candidate-view rays of store image ``image`` sample (None: the image has no pose)."""
        camera = self.geometry.cameras[image]
        if camera is None:
            return None
        if image not in self._casts:
            directions, _ = camera.rays(self.geometry.cast_pixels)
            self._casts[image] = self.geometry.grid.footprint(camera.origin, directions)
        return self._casts[image]

    def compute_all(self) -> None:
        """Compute every posed image's view and candidate-view footprint now (benchmarks time steps apart
        from this one-off cost)."""
        for image, camera in enumerate(self.geometry.cameras):
            if camera is not None:
                self.view(image)
                self.cast(image)

    def _trace(self, image: int, pixels: np.ndarray) -> RayTrace:
        camera = self.geometry.cameras[image]
        directions, lengths = camera.depth_rays(self.geometry.depth(image), pixels)
        return self.geometry.grid.trace(camera.origin, directions, lengths)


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


def voxel_weights(belief: np.ndarray, occupied: np.ndarray, passes: np.ndarray, surface_rate: float) -> np.ndarray:
    """Unnormalised probability that the target is in each voxel: its belief times how likely it is a surface
    (1 if ``occupied``, 0 if rays passed it and it is not, ``surface_rate`` while unobserved)."""
    return belief * np.where(occupied, 1.0, np.where(passes > 0, 0.0, surface_rate))


def view_evidence(
    ends: np.ndarray, lengths: np.ndarray, inside: np.ndarray, box_ends: np.ndarray, miss_range: float
) -> tuple[np.ndarray, np.ndarray]:
    """The voxels a view's evidence bears on.

    Parameters
    ----------
    ends, lengths
        The end voxel (-1: none) and length (metres) of each of the view's rays.
    inside
        Bool: which of those rays pass through the target's top box.
    box_ends
        The end voxels of the extra rays inside the box (empty without a box).
    miss_range
        Metres within which a surface outside the box counts as a miss.

    Returns
    -------
    in_box, missed
        The distinct surface voxels seen inside the top box, and those seen outside it within range.
    """
    in_box = np.unique(np.concatenate([ends[inside], box_ends]))
    in_box = in_box[in_box >= 0]
    missed = np.setdiff1d(ends[~inside & (ends >= 0) & (lengths <= miss_range)], in_box)
    return in_box, missed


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
        self._footprints: tuple[str, ScanFootprints] | None = None  # the last scan's only: they are large
        self.sensor = SensorModel.calibrate(context.store, self.config.calibration_bins, self.config.miss_factor)

    # -- episode ---------------------------------------------------------------------------------------
    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.rng = rng
        self.features = self.context.scan(info["scan"])
        self.geometry = self._scan_geometry(info["scan"])
        self._prepare(info["scan"])
        self.map = self.geometry.grid.empty()
        self.belief = np.ones(self.map.count)
        self._occupied = self.map.occupied()
        self._weights = voxel_weights(self.belief, self._occupied, self.map.passes, self.config.surface_rate)
        self._total = float(self._weights.sum())
        self.box_mass = 0.0
        self._observed = None  # (step, image) of the last view integrated

    def act(self, obs: dict, info: dict) -> int:
        if self.wants_to_declare(obs, info):
            return DECLARE
        here = self.features.image_index(info["image"])
        moves = legal_moves(obs)
        scores = self.view_masses([int(self.features.moves[here, a - 1]) for a in moves])
        best = moves[scores >= scores.max() * (1 - 1e-9)]
        return int(self.rng.choice(best))

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        self.observe(obs, info)
        return self.box_mass >= self.config.declare_mass

    # -- belief ----------------------------------------------------------------------------------------
    def observe(self, obs: dict, info: dict) -> None:
        """Integrate the current view and its evidence about the target (once per step)."""
        key = (info["step"], info["image"])
        if key == self._observed:
            return
        self._observed = key
        local = self.features.image_index(info["image"])
        camera = self.geometry.cameras[local]
        if camera is None:  # an image without a pose (real AVD): nothing to place in the map
            self.box_mass = 0.0
            return
        box = np.asarray(self.features.top_boxes[local, target_row(info)], dtype=np.float64)
        has_box = bool(box[0] >= 0)
        ends, lengths, box_ends, touched = self._integrate(local, camera, box if has_box else None)
        pixels = self.geometry.pixels
        inside = ((pixels >= box[:2]) & (pixels < box[2:])).all(axis=1) if has_box else np.zeros(len(pixels), bool)
        in_box, missed = view_evidence(ends, lengths, inside, box_ends, self.config.miss_range)
        if has_box:
            self.belief[in_box] *= self.sensor.ratio(target_confidence(obs, info))
        self.belief[missed] *= self.sensor.miss
        self._settle(touched, np.concatenate([in_box, missed]))
        self.box_mass = float(self._weights[in_box].sum() / self._total) if has_box else 0.0

    def view_masses(self, images: list[int]) -> np.ndarray:
        """Float [len(images)]: the probability (unnormalised) that the view from each store image would see
        in the map of this step's :meth:`observe` (0 for an image without a pose)."""
        casts = [self.footprints.cast(i) for i in images]
        posed = [k for k, cast in enumerate(casts) if cast is not None]
        masses = np.zeros(len(images))
        masses[posed] = cast_masses([casts[k] for k in posed], self._occupied, self._weights)
        return masses

    def _integrate(self, image: int, camera: Camera, box: np.ndarray | None):
        """Add the view of posed store image ``image`` (and the rays inside ``box``, if any) to the map.

        Returns
        -------
        ends, lengths, box_ends, touched
            The view's ray end voxels and lengths, the box rays' end voxels, and the voxels whose counts
            changed (a list of arrays, each of distinct voxels).
        """
        view = self.footprints.view(image)
        self.map.add(view)
        if box is None:
            return view.ends, view.lengths, NO_VOXELS, [view.touched]
        boxed = self.footprints.box(image, box)
        self.map.add(boxed)
        return view.ends, view.lengths, boxed.ends, [view.touched, boxed.touched]

    def _settle(self, touched: list[np.ndarray], changed: np.ndarray) -> None:
        """Bring the surfaces, weights and their total up to date after the counts of the ``touched``
        voxels and the beliefs of the ``changed`` ones (among them) changed."""
        peak = self.belief[changed].max(initial=0.0)
        if peak > 1:  # only ratios matter; keeping the largest belief at 1 keeps long products in range
            self.belief /= peak
            self._weights /= peak
            self._total /= peak
        for voxels in touched:  # one array of distinct voxels at a time, so each change is counted once
            before = self._weights[voxels].sum()
            self._occupied[voxels] = occupied = self.map.occupied(voxels)
            self._weights[voxels] = voxel_weights(
                self.belief[voxels], occupied, self.map.passes[voxels], self.config.surface_rate
            )
            self._total += self._weights[voxels].sum() - before

    def _prepare(self, scan: str) -> None:
        """Start the scan's footprints, unless the last episode's scan was the same."""
        if self._footprints is None or self._footprints[0] != scan:
            self._footprints = None  # free the last scan's first
            self._footprints = (scan, ScanFootprints(self.geometry, self.config.box_rays))
        self.footprints = self._footprints[1]

    def _scan_geometry(self, scan: str) -> ScanGeometry:
        if scan not in self._geometry:
            world_scan = self.context.world.scan(scan)
            self._geometry[scan] = ScanGeometry.build(world_scan, self.features.image_names, self.config)
        return self._geometry[scan]
