"""The Bayesian planner as it was before its footprints (issue 19), kept only as the reference of
``avos bench bayesian`` (speed and action agreement); evaluations use :class:`~avos.baselines.bayesian.BayesianPolicy`.

Its rules are the planner's own (it is a subclass); what differs is how a step is computed: every view's
rays are traced afresh from its depth image into the whole grid, the whole grid's surfaces and weights are
recomputed and renormalised, and each candidate pose is ray-cast on its own into a grid-sized mask.
"""

from __future__ import annotations

import numpy as np

from avos.baselines.bayesian import NO_VOXELS, BayesianPolicy, voxel_weights
from avos.baselines.voxels import Camera, box_grid


class ReferenceBayesianPolicy(BayesianPolicy):
    """The whole-grid implementation of :class:`BayesianPolicy` (the same decisions, up to rounding)."""

    name = "bayesian-reference"

    def _prepare(self, scan: str) -> None:
        """Nothing to compute ahead: every step works on the whole grid."""

    def _integrate(self, image: int, camera: Camera, box: np.ndarray | None):
        depth = self.geometry.depth(image)
        directions, lengths = camera.depth_rays(depth, self.geometry.pixels)
        ends = self.map.integrate(camera.origin, directions, lengths)
        if box is None:
            return ends, lengths, NO_VOXELS, None
        box_directions, box_lengths = camera.depth_rays(depth, box_grid(box, self.config.box_rays))
        return ends, lengths, self.map.integrate(camera.origin, box_directions, box_lengths), None

    def _settle(self, touched, changed) -> None:
        self.belief /= self.belief.max()  # only ratios matter; this keeps long products from underflowing
        self._occupied = self.map.occupied()
        self._weights = voxel_weights(self.belief, self._occupied, self.map.passes, self.config.surface_rate)
        self._total = float(self._weights.sum())

    def view_masses(self, images: list[int]) -> np.ndarray:
        masses = np.zeros(len(images))
        for k, image in enumerate(images):
            camera = self.geometry.cameras[image]
            if camera is not None:
                directions, _ = camera.rays(self.geometry.cast_pixels)
                masses[k] = self._weights[self.map.cast(camera.origin, directions, self._occupied)].sum()
        return masses
