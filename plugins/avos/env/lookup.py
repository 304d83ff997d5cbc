"""Embedding tables for index observations: the env emits row numbers, the network gathers the rows itself.

An index observation holds ``view`` and ``crop`` as int64 [1] row numbers instead of the embeddings:

``view``  row of the view table (float16 [R, D]): every image of the store, scans in name order.
``crop``  row of the crop table (float16 [M + 1, D]): row 0 is zeros ("the target class has no box"),
          then every scan's ``crops`` array, scans in name order; the store's ``crop_index`` -1 becomes 0.

The tables of a store on disk are written once, next to it, as ``STORE/lookup/view.npy`` and
``STORE/lookup/crops.npy`` (with ``lookup.json`` naming the scans and their array checksums, so that a
store whose features were rebuilt gets new tables). Numbering every scan of the store, not only the ones an
env loads, lets envs over different splits share the tables, and a model trained on one split run on another.
Tables built in memory (no store folder) number the env's own :class:`~avos.env.tables.SearchTables` rows.
"""

from __future__ import annotations

import fcntl
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.dataset.instances import NUM_INSTANCES
from avos.env.tables import SearchTables
from avos.fileio import atomic_path, write_json_atomic
from avos.store import open_scan_features, open_store, read_manifest

LOOKUP_DIR = "lookup"
TABLE_FILES = {"view": "view.npy", "crop": "crops.npy"}  # observation key → file in STORE/lookup


@dataclass(eq=False)
class LookupTables:
    """The two embedding tables of index observations and where each env image's rows are in them.

    Attributes
    ----------
    view, crop
        Float16 [R, D] and [M + 1, D] (crop row 0 zeros), memory-mapped when read from a store.
    view_rows
        Int64 [N]: the view row of each global image of the env's tables.
    crop_rows
        Int64 [N * 33]: the crop row of each (image, class row), 0 where the class has no box.
    paths
        ``{"view": Path, "crop": Path}`` of the ``.npy`` files, or None for in-memory tables.
    """

    view: np.ndarray
    crop: np.ndarray
    view_rows: np.ndarray
    crop_rows: np.ndarray
    paths: dict[str, Path] | None

    def arrays(self) -> dict[str, np.ndarray]:
        """Observation key → table, the argument of :func:`expand_observation`."""
        return {"view": self.view, "crop": self.crop}


def expand_observation(obs: dict[str, np.ndarray], tables: dict[str, np.ndarray], dtype="float32") -> dict:
    """The full observation of an index observation (one or a batch): each indexed key's rows looked up.

    Parameters
    ----------
    obs
        An observation whose ``tables`` keys hold int row numbers shaped ``(..., 1)``.
    tables
        Key → table, e.g. :meth:`LookupTables.arrays` or ``SearchVecEnv.lookup.arrays()``.
    dtype
        The dtype of the looked-up embeddings (the env's ``embedding_dtype``).
    """
    full = dict(obs)
    for key, table in tables.items():
        full[key] = np.asarray(table[np.asarray(obs[key])[..., 0]], dtype=dtype)
    return full


def observation_lookup(tables: SearchTables, observation: str) -> tuple[LookupTables | None, tuple[int, int] | None]:
    """The lookup tables of an env's ``observation`` mode and their (view, crop) row counts; (None, None) for "full".

    Raises
    ------
    ValueError
        When ``observation`` is neither "full" nor "index".
    """
    if observation not in ("full", "index"):
        raise ValueError(f"observation must be 'full' or 'index', not {observation!r}.")
    if observation == "full":
        return None, None
    lookup = lookup_tables(tables)
    return lookup, (len(lookup.view), len(lookup.crop))


def lookup_tables(tables: SearchTables) -> LookupTables:
    """The lookup tables for an env over ``tables``: the store's (written if missing or stale), else in memory."""
    if not (Path(tables.path) / "store.json").is_file():
        rows = np.arange(tables.num_images, dtype=np.int64)
        return LookupTables(tables.view, tables.crops, rows, tables.crop_row, None)
    store = Path(tables.path).resolve()  # absolute paths: a saved model finds them from any folder
    layout = _store_layout(store)
    paths = {key: store / LOOKUP_DIR / name for key, name in TABLE_FILES.items()}
    # one process at a time checks and (re)writes: the rewrite replaces the folder, which another process must not
    # read half-way (two seeds starting at once on a new store did: crops.npy was briefly missing)
    with open(store / f".{LOOKUP_DIR}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if _recorded_layout(store) != layout:
            _write_tables(store, layout)
    order = list(layout)  # the store's scans, in name order
    loaded = [order.index(scan) for scan in tables.scans]
    view_counts = np.array([layout[scan]["view"] for scan in order], dtype=np.int64)
    crop_counts = np.array([layout[scan]["crops"] for scan in order], dtype=np.int64)
    same_views = np.array_equal(view_counts[loaded], np.diff(tables.offsets))
    if not same_views or 1 + crop_counts[loaded].sum() != len(tables.crops):
        raise AvosError(f"{store}: its features changed since the env loaded them; create the env again.")
    # each scan's first row in the store tables and in the env's tables (crop row 0 is the zero row in both)
    store_view = np.cumsum(view_counts) - view_counts
    store_crop = 1 + np.cumsum(crop_counts) - crop_counts
    env_crop = 1 + np.cumsum(crop_counts[loaded]) - crop_counts[loaded]
    view_shift = store_view[loaded] - tables.offsets[:-1]
    crop_shift = store_crop[loaded] - env_crop
    view_rows = np.arange(tables.num_images, dtype=np.int64) + view_shift[tables.scan_of]
    scan_of_entry = np.repeat(tables.scan_of, NUM_INSTANCES)
    crop_rows = np.where(tables.crop_row > 0, tables.crop_row + crop_shift[scan_of_entry], 0).astype(np.int64)
    view, crop = (np.load(paths[key], mmap_mode="r") for key in TABLE_FILES)
    return LookupTables(view, crop, view_rows, crop_rows, paths)


def _store_layout(store: Path) -> dict[str, dict]:
    """Scan → its view and crop row counts and checksums, from the manifests, scans in name order."""
    layout = {}
    for scan in open_store(store).scan_names():
        arrays = read_manifest(store / scan)["arrays"]
        layout[scan] = {
            "view": arrays["view"]["shape"][0],
            "crops": arrays["crops"]["shape"][0],
            "view_sha256": arrays["view"]["sha256"],
            "crops_sha256": arrays["crops"]["sha256"],
        }
    return layout


def _recorded_layout(store: Path) -> dict | None:
    """The layout the store's lookup tables were written for, or None without (whole) tables."""
    folder = store / LOOKUP_DIR
    if not all((folder / name).is_file() for name in TABLE_FILES.values()):
        return None
    try:
        return json.loads((folder / "lookup.json").read_text())["scans"]
    except (OSError, ValueError, KeyError):
        return None


def _write_tables(store: Path, layout: dict[str, dict]) -> None:
    """Write ``STORE/lookup`` (both tables and ``lookup.json``) in one atomic folder rename."""
    features = [open_scan_features(store / scan) for scan in layout]  # checksums: written once
    dim = features[0].view.shape[1]
    with atomic_path(store / LOOKUP_DIR) as tmp:
        tmp.mkdir()
        np.save(tmp / TABLE_FILES["view"], np.concatenate([f.view for f in features]).astype(np.float16))
        crops = [np.zeros((1, dim), np.float16)] + [np.asarray(f.crops, np.float16) for f in features]
        np.save(tmp / TABLE_FILES["crop"], np.concatenate(crops))
        write_json_atomic(tmp / "lookup.json", {"scans": layout})
