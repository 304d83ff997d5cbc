"""Synthetic AVD worlds: presets, and `make_world`, which writes every scan, the product images and the splits."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from avos import AvosError
from avos.config import Strict
from avos.dataset.writer import write_instance_id_map
from avos.fileio import remove_leftovers, write_json_atomic
from avos.parallel import run_units
from avos.synthetic.products import write_products
from avos.synthetic.scan import ScanSpec, generate_scan

SPLITS = ("train", "test_arrangement", "test_apartment")


class WorldPreset(Strict):
    """A world's shape: how many homes of each difficulty, how they are split, how big and how rendered."""

    train: list[str]  # difficulty of each training home (arrangement 1)
    test_arrangement: list[int]  # indices into `train` whose second arrangement is a test scan
    test_apartment: list[str]  # difficulty of each new test home
    width: int = 480
    height: int = 270
    scale: float = 1.0
    spacing: dict[str, float] = {"simple": 0.35, "medium": 0.4, "hard": 0.45}
    min_pixels: int = 6
    product_size: int = 160  # product images: pixels, azimuths × elevations per instance
    product_azimuths: int = 8
    product_elevations: list[float] = [0.0, 25.0, 45.0]


PRESETS: dict[str, WorldPreset] = {
    # The paper's split: 12 training scans (2 simple, 5 medium, 5 hard), second arrangements of a simple, a medium
    # and a hard training home, and two new homes (simple, hard).
    "paper": WorldPreset(
        train=["simple"] * 2 + ["medium"] * 5 + ["hard"] * 5,
        test_arrangement=[0, 2, 7],
        test_apartment=["simple", "hard"],
    ),
    # The same structure, fewer and smaller scans (the demo).
    "small": WorldPreset(
        train=["simple", "medium", "hard"],
        test_arrangement=[0, 1, 2],
        test_apartment=["simple", "hard"],
        scale=0.85,
        spacing={"simple": 0.45, "medium": 0.5, "hard": 0.6},
    ),
    # For tests: three small scans at a low resolution.
    "tiny": WorldPreset(
        train=["simple", "medium"],
        test_arrangement=[0],
        test_apartment=["simple"],
        width=256,
        height=144,
        spacing={"simple": 0.6, "medium": 0.9, "hard": 1.0},
        product_size=96,
        product_azimuths=6,
        product_elevations=[0.0, 35.0],
    ),
}
FIRST_HOME = 101  # synthetic homes are numbered from 101, apart from real AVD's Home_001..Home_016


def world_specs(preset: WorldPreset, seed: int) -> dict[str, dict[str, ScanSpec]]:
    """Split name → {scan name: spec} for a preset and seed."""

    def spec(home: int, arrangement: int, difficulty: str) -> ScanSpec:
        return ScanSpec(
            home=home,
            arrangement=arrangement,
            difficulty=difficulty,
            seed=seed,
            width=preset.width,
            height=preset.height,
            scale=preset.scale,
            spacing=preset.spacing[difficulty],
            min_pixels=preset.min_pixels,
        )

    train = [spec(FIRST_HOME + i, 1, d) for i, d in enumerate(preset.train)]
    arrangement = [spec(train[i].home, 2, train[i].difficulty) for i in preset.test_arrangement]
    first_new = FIRST_HOME + len(train)
    apartment = [spec(first_new + i, 1, d) for i, d in enumerate(preset.test_apartment)]
    groups = zip(SPLITS, (train, arrangement, apartment), strict=True)
    return {name: {s.name: s for s in specs} for name, specs in groups}


def make_world(
    out: str | Path,
    preset: str = "small",
    seed: int = 0,
    workers: int = 1,
    width: int | None = None,
    height: int | None = None,
    on_scan: Callable[[dict], None] | None = None,
    executor: str = "local",
    ray_address: str | None = None,
) -> dict[str, dict[str, str]]:
    """Write a synthetic AVD-format world into ``out``; scans already there are kept (resume).

    Parameters
    ----------
    out
        The world folder (created).
    preset
        ``tiny`` | ``small`` | ``paper``.
    seed
        Fixes everything: the same seed gives byte-identical files.
    workers
        Worker processes, one scan each at a time.
    width, height
        Override the preset's resolution (keep 16:9).
    on_scan
        Called with each finished scan's summary (for progress bars).
    executor, ray_address
        Local worker processes or Ray tasks (:func:`avos.parallel.run_units`); the same bytes either way.

    Returns
    -------
    dict
        The splits written to ``splits.json``: split → {scan: difficulty}.
    """
    if preset not in PRESETS:
        raise AvosError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}.")
    chosen = PRESETS[preset].model_copy()
    if width or height:
        chosen = chosen.model_copy(update={"width": width or chosen.width, "height": height or chosen.height})
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise AvosError(f"{out}: exists and is not a folder; choose another --out.")
    out.mkdir(parents=True, exist_ok=True)
    remove_leftovers(out)  # of scans a killed run was writing
    specs = world_specs(chosen, seed)
    world_file = out / "world.json"
    description = {"generator": "avos.synthetic", "preset": preset, "seed": seed, **chosen.model_dump()}
    if world_file.is_file():
        if json.loads(world_file.read_text()) != description:
            raise AvosError(f"{world_file}: this folder holds another world (other preset, seed or size); "
                            "use another --out or delete the folder.")  # fmt: skip
    write_json_atomic(world_file, description)
    write_instance_id_map(out)
    splits = {name: {scan: s.difficulty for scan, s in group.items()} for name, group in specs.items()}
    write_json_atomic(out / "splits.json", splits)
    write_products(out, chosen.product_size, chosen.product_azimuths, tuple(chosen.product_elevations))
    todo = []
    for spec in (s for group in specs.values() for s in group.values()):
        if (out / spec.name).is_dir():  # scans appear whole (atomic rename), so one that exists is done
            if on_scan:
                on_scan({"scan": spec.name, "skipped": True})
        else:
            todo.append((spec, out))
    for _, summary in run_units(generate_scan, todo, workers, executor, ray_address):
        if on_scan:
            on_scan(summary)
    return splits
