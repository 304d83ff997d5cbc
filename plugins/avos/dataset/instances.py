"""The 33 AVD instances, look-alike groups, box difficulty, image names and the paper's splits (docs/guides/task.md,
"Scans on disk" and "The task")."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

INSTANCE_NAMES: tuple[str, ...] = (
    "advil_liqui_gels",
    "aunt_jemima_original_syrup",
    "bumblebee_albacore",
    "cholula_chipotle_hot_sauce",
    "coca_cola_glass_bottle",
    "crest_complete_minty_fresh",
    "crystal_hot_sauce",
    "expo_marker_red",
    "hersheys_bar",
    "honey_bunches_of_oats_honey_roasted",
    "honey_bunches_of_oats_with_almonds",
    "hunts_sauce",
    "listerine_green",
    "mahatma_rice",
    "nature_valley_granola_thins_dark_chocolate",
    "nutrigrain_harvest_blueberry_bliss",
    "pepto_bismol",
    "pringles_bbq",
    "progresso_new_england_clam_chowder",
    "quaker_chewy_low_fat_chocolate_chunk",
    "red_bull",
    "softsoap_clear",
    "softsoap_gold",
    "softsoap_white",
    "spongebob_squarepants_fruit_snaks",
    "tapatio_hot_sauce",
    "vo5_tea_therapy_healthful_green_tea_smoothing_shampoo",
    "nature_valley_sweet_and_salty_nut_almond",
    "nature_valley_sweet_and_salty_nut_cashew",
    "nature_valley_sweet_and_salty_nut_peanut",
    "nature_valley_sweet_and_salty_nut_roasted_mix_nut",
    "paper_plate",
    "red_cup",
)
NUM_INSTANCES = len(INSTANCE_NAMES)  # 33; id i is INSTANCE_NAMES[i - 1], id 0 is background
INSTANCE_IDS: dict[str, int] = {name: i + 1 for i, name in enumerate(INSTANCE_NAMES)}

# Finding any member of a look-alike group counts as finding the target.
LOOKALIKE_GROUPS: tuple[frozenset[int], ...] = (
    frozenset({22, 23, 24}),  # soap
    frozenset({15, 28, 29, 30, 31}),  # snack bars
    frozenset({10, 11}),  # cereal
)


def group_of(instance_id: int) -> frozenset[int]:
    """The ids that count as the target ``instance_id`` (its look-alike group, or itself alone)."""
    for group in LOOKALIKE_GROUPS:
        if instance_id in group:
            return group
    return frozenset({instance_id})


def group_matrix() -> np.ndarray:
    """Bool [34, 34]: ``m[target, other]`` is True when ``other`` counts as ``target`` (row/col 0 unused)."""
    m = np.zeros((NUM_INSTANCES + 1, NUM_INSTANCES + 1), dtype=bool)
    for t in range(1, NUM_INSTANCES + 1):
        m[t, sorted(group_of(t))] = True
    return m


def target_rows(present_names: Iterable[str], in_view: np.ndarray) -> np.ndarray:
    """The class rows (instance id - 1) a task in a scan may target, sorted.

    Parameters
    ----------
    present_names
        The instances the scan holds (its ``present_instance_names.txt``).
    in_view
        Bool [N, 33]: image i holds a ground-truth box of a member of class j's look-alike group.

    Returns
    -------
    numpy.ndarray
        Int64 rows of the present instances in view somewhere in the scan. A look-alike standing in the
        scan does not make an absent instance a target: the group only decides what a declaration finds.
    """
    present = np.zeros(NUM_INSTANCES, bool)
    present[[INSTANCE_IDS[name] - 1 for name in present_names]] = True
    return np.flatnonzero(present & np.asarray(in_view).any(axis=0))


TEST_OBJECTS: tuple[str, ...] = (
    "aunt_jemima_original_syrup",
    "mahatma_rice",
    "coca_cola_glass_bottle",
    "spongebob_squarepants_fruit_snaks",
    "tapatio_hot_sauce",
)
UNFAMILIAR_OBJECTS: tuple[str, ...] = (
    "crystal_hot_sauce",
    "bumblebee_albacore",
    "quaker_chewy_low_fat_chocolate_chunk",
    "nature_valley_sweet_and_salty_nut_almond",
    "crest_complete_minty_fresh",
)
TRAINING_OBJECTS: tuple[str, ...] = tuple(
    n for n in INSTANCE_NAMES if n != "paper_plate" and n not in UNFAMILIAR_OBJECTS
)

# The paper's split of real AVD (docs/guides/task.md, "Scans on disk"), with each test scan's difficulty.
PAPER_SPLITS: dict[str, dict[str, str]] = {
    "train": {
        s: ""
        for s in (
            "Home_001_1", "Home_002_1", "Home_003_1", "Home_004_1", "Home_004_2", "Home_005_1", "Home_006_1",
            "Home_007_1", "Home_008_1", "Home_011_1", "Home_013_1", "Home_014_1", "Home_014_2", "Home_016_1",
        )
    },
    "test_arrangement": {"Home_005_2": "simple", "Home_001_2": "medium", "Home_003_2": "hard"},
    "test_apartment": {"Home_015_1": "simple", "Home_010_1": "hard"},
}  # fmt: skip

DIFFICULTY_THRESHOLDS = ((300, 100), (200, 75), (100, 50), (50, 30))  # (max side, min side) at 1920 px wide


def box_difficulty(width: float, height: float, image_width: int = 1920) -> int:
    """AVD box difficulty 1 (large) .. 5 (tiny) from a box's size, thresholds scaled to ``image_width``."""
    scale = image_width / 1920.0
    maxd, mind = max(width, height), min(width, height)
    for level, (tmax, tmin) in enumerate(DIFFICULTY_THRESHOLDS, start=1):
        if maxd >= tmax * scale and mind >= tmin * scale:
            return level
    return 5


SCENE_TYPES = ("Home", "Office", "Gen")


def image_name(scene_type: int, home: int, scan: int, index: int, kind: int = 1, camera: int = 1) -> str:
    """The 15-digit AVD image name without extension (``kind`` 1 = RGB, 3 = depth)."""
    return f"{scene_type:01d}{home:03d}{scan:01d}{index:06d}{camera:02d}{kind:02d}"


def scan_name_of_image(name: str) -> str:
    """The scan folder an AVD image belongs to (``2101...`` → ``Gen_101_1``)."""
    return f"{SCENE_TYPES[int(name[0])]}_{name[1:4]}_{name[4]}"


def depth_name(rgb_name: str) -> str:
    """The depth PNG's file name for an RGB file name (first 13 characters + ``03.png``)."""
    return rgb_name[:13] + "03.png"
