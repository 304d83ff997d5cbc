"""Synthetic AVD worlds: presets, and `make_world`, which writes every scan, the product images and the splits."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

from avos import AvosError
from avos.config import Strict
from avos.dataset.splits import SPLIT_NAMES, TRAIN, VALIDATION
from avos.dataset.world import DIFFICULTIES
from avos.dataset.writer import write_instance_id_map
from avos.fileio import remove_leftovers, write_json_atomic
from avos.parallel import run_units
from avos.synthetic.products import write_products
from avos.synthetic.scan import ScanSpec, generate_scan
from pydantic import Field, ValidationError

# Arrangement numbers of a home: 1 is trained on, 2 is the test arrangement, 3 the validation arrangement, 4..9 the
# further training arrangements. Fixed slots: a scan's number (and so its bytes) never depends on which other scans
# the world holds.
TEST_ARRANGEMENT, VALIDATION_ARRANGEMENT, FIRST_EXTRA_ARRANGEMENT, LAST_ARRANGEMENT = 2, 3, 4, 9


class WorldPreset(Strict):
    """A world's shape: how many homes of each difficulty, how they are split, how big and how rendered.

    Homes are numbered from :data:`FIRST_HOME` in this order: the training homes, the test homes, the validation
    homes, then the further training homes (``extra_train_homes`` rounds of one simple, one medium and one hard
    home). Each group only appends, so enlarging a world shifts no home of the smaller one.
    """

    train: list[str]  # difficulty of each training home (arrangement 1)
    test_arrangement: list[int]  # indices into `train` whose second arrangement is a test scan
    test_apartment: list[str]  # difficulty of each new test home
    validation_arrangement: list[int] = []  # indices into `train` whose third arrangement is a validation scan
    validation_apartment: list[str] = []  # difficulty of each new validation home
    train_arrangements: int = Field(1, ge=1, le=LAST_ARRANGEMENT - FIRST_EXTRA_ARRANGEMENT + 2)  # per home
    extra_train_homes: int = Field(0, ge=0, le=250)  # further training homes of each difficulty (homes end at 999)
    width: int = 480
    height: int = 270
    scale: float = 1.0
    spacing: dict[str, float] = {"simple": 0.35, "medium": 0.4, "hard": 0.45}
    min_pixels: int = 6
    product_size: int = 160  # product images: pixels, azimuths × elevations per instance
    product_azimuths: int = 8
    product_elevations: list[float] = [0.0, 25.0, 45.0]


PAPER = WorldPreset(
    train=["simple"] * 2 + ["medium"] * 5 + ["hard"] * 5,
    test_arrangement=[0, 2, 7],
    test_apartment=["simple", "hard"],
    validation_arrangement=[1, 3, 8],
    validation_apartment=["simple", "medium", "hard"],
)
PRESETS: dict[str, WorldPreset] = {
    # The paper's split: 12 training scans (2 simple, 5 medium, 5 hard), second arrangements of a simple, a medium
    # and a hard training home, and two new homes (simple, hard); for validation, third arrangements of three other
    # training homes (simple, medium, hard) and a new home of each difficulty.
    "paper": PAPER,
    # The paper's world with 4× its training scans: a second arrangement of each training home and four further
    # homes of each difficulty, two arrangements each (48 training scans); the same test and validation scans.
    "paper-x4": PAPER.model_copy(update={"train_arrangements": 2, "extra_train_homes": 4}),
    # The same structure, fewer and smaller scans (the demo); validation: the medium home's third arrangement and
    # a new simple and a new hard home.
    "small": WorldPreset(
        train=["simple", "medium", "hard"],
        test_arrangement=[0, 1, 2],
        test_apartment=["simple", "hard"],
        validation_arrangement=[1],
        validation_apartment=["simple", "hard"],
        scale=0.85,
        spacing={"simple": 0.45, "medium": 0.5, "hard": 0.6},
    ),
    # For tests: four small scans at a low resolution, and one validation scan (a third arrangement).
    "tiny": WorldPreset(
        train=["simple", "medium"],
        test_arrangement=[0],
        test_apartment=["simple"],
        validation_arrangement=[0],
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
    """Split name → {scan name: spec} for a preset and seed (the splits of :mod:`avos.dataset.splits`)."""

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

    homes = [spec(FIRST_HOME + i, 1, d) for i, d in enumerate(preset.train)]
    test_homes = [spec(FIRST_HOME + len(homes) + i, 1, d) for i, d in enumerate(preset.test_apartment)]
    first = FIRST_HOME + len(homes) + len(test_homes)
    validation_homes = [spec(first + i, 1, d) for i, d in enumerate(preset.validation_apartment)]
    first += len(validation_homes)
    rounds = range(len(DIFFICULTIES) * preset.extra_train_homes)
    extra_homes = [spec(first + i, 1, DIFFICULTIES[i % len(DIFFICULTIES)]) for i in rounds]
    further = range(FIRST_EXTRA_ARRANGEMENT, FIRST_EXTRA_ARRANGEMENT + preset.train_arrangements - 1)
    train = [replace(home, arrangement=k) for home in homes + extra_homes for k in (1, *further)]
    splits = {
        TRAIN: train,
        VALIDATION: [replace(homes[i], arrangement=VALIDATION_ARRANGEMENT) for i in preset.validation_arrangement]
        + validation_homes,
        "test_arrangement": [replace(homes[i], arrangement=TEST_ARRANGEMENT) for i in preset.test_arrangement],
        "test_apartment": test_homes,
    }
    return {name: {s.name: s for s in splits[name]} for name in SPLIT_NAMES}


def resolve_preset(preset: str, **changes) -> WorldPreset:
    """The preset ``preset`` with the fields in ``changes`` set (None: the preset's own), each validated.

    Raises
    ------
    AvosError
        For an unknown preset, or a value out of range (named as the make-world option that sets it).
    """
    if preset not in PRESETS:
        raise AvosError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}.")
    chosen = PRESETS[preset].model_copy(deep=True)
    for key, value in changes.items():
        if value is not None:
            try:
                setattr(chosen, key, value)  # validated on assignment
            except ValidationError as exc:
                raise AvosError(f"--{key.replace('_', '-')} {value}: {exc.errors()[0]['msg'].lower()}.") from None
    return chosen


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
    *,
    train_arrangements: int | None = None,
    extra_train_homes: int | None = None,
) -> dict[str, dict[str, str]]:
    """Write a synthetic AVD-format world into ``out``; scans already there are kept (resume).

    Parameters
    ----------
    out
        The world folder (created).
    preset
        ``tiny`` | ``small`` | ``paper`` | ``paper-x4``.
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
    train_arrangements, extra_train_homes
        Override the preset's (:class:`WorldPreset`): arrangements trained on per training home (at most 7) and
        further training homes of each difficulty, at the preset's size. They only add training scans: the
        validation and test scans stay byte-identical to the preset's.

    Returns
    -------
    dict
        The splits written to ``splits.json``: split → {scan: difficulty}.

    Raises
    ------
    AvosError
        For an unknown preset, a bad option, a folder holding another world, or a scan folder there made with
        other settings (one copied from another world, say).
    """
    chosen = resolve_preset(preset, width=width, height=height, train_arrangements=train_arrangements,
                            extra_train_homes=extra_train_homes)  # fmt: skip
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
            raise AvosError(f"{world_file}: this folder holds another world (other preset, seed, size or options); "
                            "use another --out or delete the folder.")  # fmt: skip
    write_json_atomic(world_file, description)
    write_instance_id_map(out)
    splits = {name: {scan: s.difficulty for scan, s in group.items()} for name, group in specs.items()}
    write_json_atomic(out / "splits.json", splits)
    write_products(out, chosen.product_size, chosen.product_azimuths, tuple(chosen.product_elevations))
    todo = []
    for spec in (s for group in specs.values() for s in group.values()):
        if (out / spec.name).is_dir():  # scans appear whole (atomic rename), so one that exists is done
            _check_kept(out / spec.name, spec)
            if on_scan:
                on_scan({"scan": spec.name, "skipped": True})
        else:
            todo.append((spec, out))
    for _, summary in run_units(generate_scan, todo, workers, executor, ray_address):
        if on_scan:
            on_scan(summary)
    return splits


def _check_kept(folder: Path, spec: ScanSpec) -> None:
    """Refuse to keep a scan folder that another spec made (its ``synthetic_layout.json`` records the spec)."""
    layout = folder / "synthetic_layout.json"
    made = json.loads(layout.read_text())["spec"] if layout.is_file() else {}
    if made != asdict(spec):
        raise AvosError(f"{folder}: this scan was made with other settings than this world's (or is not "
                        "synthetic); delete it and run make-world again.")  # fmt: skip
