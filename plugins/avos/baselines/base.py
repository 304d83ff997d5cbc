"""What a baseline is built from (:class:`PolicyContext`), the baselines' config and helpers they share; the
interface they implement is :class:`avos.policy.Policy`.

A policy sees what the evaluation runner gets from :class:`~avos.env.SearchEnv`: the observation (``objects``
[33, 5] with the target's row flagged, ``allowed`` [7]) and the info (``scan``, ``target``, ``image``, ``step``,
...). Policies that need more (the pose graph, the top boxes in pixels, depth and camera poses) read it from
the :class:`PolicyContext`, built once per evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import Field

from avos.config import Strict
from avos.dataset import World
from avos.dataset.instances import INSTANCE_IDS
from avos.store import FeatureStore, ScanFeatures

# columns of the ``objects`` observation (docs/guides/task.md, "What the agent observes")
IS_TARGET, CENTRE_X, CENTRE_Y, SIZE, CONFIDENCE = range(5)


class BayesianConfig(Strict):
    """The voxel planner's grid, sensor model and decision rule (docs/guides/task.md, "Baselines and evaluations")."""

    voxel_size: float = Field(0.1, gt=0)  # metres
    rays: tuple[int, int] = (32, 18)  # depth rays across and down each view
    cast_rays: tuple[int, int] = (16, 9)  # rays across and down a candidate view's ray cast
    box_rays: int = Field(4, ge=1)  # extra rays across and down the target's top box
    max_range: float = Field(5.0, gt=0)  # metres a ray sees (integration and ray-cast views)
    margin: float = Field(2.5, ge=0)  # metres of grid beyond the camera positions, horizontally
    vertical_extent: float = Field(1.5, gt=0)  # metres of grid above and below the camera height
    surface_rate: float = Field(0.05, gt=0, le=1)  # chance an unobserved voxel is a surface (prior weight)
    # the sensor model is calibrated on the store's training scans: the likelihood ratio of a top box of
    # confidence c, P(c | on the target) / P(c | elsewhere), from histograms of this many bins over [0, 1]
    calibration_bins: int = Field(10, ge=1)
    # a surface seen outside the target's top box: P(the top box is elsewhere | target in view);
    # None: measured on the training scans
    miss_factor: float | None = Field(None, gt=0, le=1)
    miss_range: float = Field(3.0, gt=0)  # metres within which a miss counts (farther objects go unseen)
    declare_mass: float = Field(0.4, gt=0, le=1)  # declare when the box's voxels hold this share of the mass


class BaselinesConfig(Strict):
    """Settings of every baseline, and the agent's declaration rule (docs/guides/task.md, "Baselines and
    evaluations")."""

    threshold: float = Field(0.3, ge=0, le=1)  # random-threshold and certainty-threshold declare above it
    declare_margin: float = 0.0  # ours declares when declare's Q-value beats every other's by this (reward units)
    termination_random_p: float = Field(0.5, ge=0, le=1)  # random's chance to declare in the termination subtask
    rotating_turns: int = Field(11, ge=1)  # rotating: cw turns before it stops (11 shows all 12 headings)
    aic_threshold: float = Field(0.5, ge=0, le=1)  # AIC declares above it
    aic_weights: Path | None = None  # weights file from `avos train-aic`
    bayesian: BayesianConfig = BayesianConfig()


@dataclass(eq=False)
class PolicyContext:
    """What a policy may need, built once per evaluation.

    Attributes
    ----------
    store
        The feature store the environment runs on.
    world
        The AVD-format world the store was built from (depth and camera poses); only the Bayesian planner
        needs it.
    config
        The baselines' settings.
    """

    store: FeatureStore
    world: World | None = None
    config: BaselinesConfig = field(default_factory=BaselinesConfig)
    _scans: dict[str, ScanFeatures] = field(default_factory=dict, repr=False)

    def scan(self, name: str) -> ScanFeatures:
        """One scan's features (opened once, without re-checking checksums the environment checked)."""
        if name not in self._scans:
            self._scans[name] = self.store.scan(name, verify=False)
        return self._scans[name]


def target_row(info: dict) -> int:
    """The ``objects`` row (instance id - 1) of the episode's target."""
    return INSTANCE_IDS[info["target"]] - 1


def target_confidence(obs: dict, info: dict) -> float:
    """The confidence of the target class's top box (0 when the class has no box)."""
    return float(obs["objects"][target_row(info), CONFIDENCE])


def legal_moves(obs: dict) -> np.ndarray:
    """The move actions (1..6) that exist at the current pose."""
    return 1 + np.flatnonzero(np.asarray(obs["allowed"])[1:] > 0)


def as_float32(threshold: float) -> float:
    """A threshold rounded as the store's float32 confidences are, so "above 0.3" excludes a stored 0.3."""
    return float(np.float32(threshold))
