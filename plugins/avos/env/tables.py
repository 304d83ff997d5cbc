"""The feature store as flat lookup tables, so that an environment step is a few indexing operations.

:func:`load_tables` is the one place where a store folder becomes :class:`SearchTables`; everything past it
(both environments, the evaluation runners, the baselines' episodes) takes the tables.

All scans' arrays are concatenated, and every image gets a global index (``offsets[s] + local index``). Pose
pointers become global indices too, with an impossible move pointing back at the image itself, so the next
pose of any (image, action) pair is one lookup in ``next_pose[image * 7 + action]``. Per-class arrays are
flattened the same way: ``declarable[image * 33 + class_row]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium import spaces

from avos import AvosError
from avos.dataset.instances import NUM_INSTANCES
from avos.dataset.splits import Validation, check_disjoint, validation_of
from avos.env.rules import NUM_ACTIONS, EnvConfig
from avos.store import RERUN, ScanFeatures, check_settings, open_store


@dataclass(eq=False)
class SearchTables:
    """A store's scans as concatenated tables (N images in all, D the embedding width).

    Attributes
    ----------
    path, info
        Where the store is and its ``store.json`` (the names of :class:`~avos.store.FeatureStore`'s fields).
    scans, image_names
        The scans loaded, in table order, and each scan's image names.
    offsets
        Int64 [S + 1]: scan ``s`` holds global images ``offsets[s]`` to ``offsets[s + 1] - 1``.
    scan_of
        Int64 [N]: the scan of each global image.
    next_pose, legal
        Int64 / bool [N * 7]: the image reached by an action and whether the move exists; ``declare``
        and impossible moves stay on the image.
    allowed
        Float32 [N, 7]: the ``allowed`` observation (1 where the move exists; ``declare`` always 1).
    objects
        Float32 [N, 33, 5]: the ``objects`` observation with a zero is-target column 0.
    view
        Float16 [N, D]: whole-image embeddings.
    crops, crop_row
        Float16 [M + 1, D] crop embeddings with a zero row 0, and int64 [N * 33] each class's row in it
        (0 when the class has no box).
    declarable, in_view
        Bool [N * 33], as in the store.
    top_boxes, positions, headings
        Float32 [N, 33, 4], [N, 2], [N], as in the store.
    shortest
        Int32 [N * 33]: fewest actions from each image to a correct declaration of each class (the moves
        to the nearest declarable image + 1 for ``declare``), -1 where none is reachable (for SPL).
    targets
        Per scan, int64 class rows a task may target (:meth:`~avos.store.ScanFeatures.target_rows`).
    """

    path: Path
    info: dict
    scans: list[str]
    image_names: list[list[str]]
    offsets: np.ndarray
    scan_of: np.ndarray
    next_pose: np.ndarray
    legal: np.ndarray
    allowed: np.ndarray
    objects: np.ndarray
    view: np.ndarray
    crops: np.ndarray
    crop_row: np.ndarray
    declarable: np.ndarray
    in_view: np.ndarray
    top_boxes: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    shortest: np.ndarray
    targets: list[np.ndarray]

    def __post_init__(self) -> None:
        self.flat_image_names = [name for names in self.image_names for name in names]  # by global index
        self._name_index = [{n.removesuffix(".jpg"): i for i, n in enumerate(names)} for names in self.image_names]

    @property
    def embedding_dim(self) -> int:
        return self.view.shape[1]

    @property
    def num_images(self) -> int:
        return len(self.scan_of)

    def scan_index(self, scan: str) -> int:
        """Table position of ``scan``, or an error naming it."""
        try:
            return self.scans.index(scan)
        except ValueError:
            raise AvosError(
                f"{self.path}: scan {scan!r} is not loaded (loaded: {', '.join(self.scans)}); load the tables "
                f"with it (load_tables(store, scans=[...])) or pick another scan."
            ) from None

    def image_index(self, scan_index: int, name: str) -> int:
        """Global index of image ``name`` (``.jpg`` optional) of a scan, or an error naming it."""
        local = self._name_index[scan_index].get(name.removesuffix(".jpg"))
        if local is None:
            raise AvosError(f"{self.path}: scan {self.scans[scan_index]} has no image {name!r}.")
        return int(self.offsets[scan_index]) + local

    def image_name(self, image: int) -> str:
        """The file name of a global image."""
        return self.flat_image_names[image]

    def present_rows(self, scan_index: int) -> np.ndarray:
        """Class rows (instance id - 1) a task in the scan may target: instances present in it (its
        ``present_instance_names.txt``), in view somewhere in it. A look-alike standing in for an absent
        instance does not make it present (it only counts when declaring)."""
        return self.targets[scan_index]

    def check_settings(self, config: EnvConfig) -> None:
        """An error naming the first store setting (proposals, embedding model) that differs from ``config``'s."""
        check_env_settings(self.info, self.path, config)

    def split_scans(self, split: str) -> list[str]:
        """The scans of ``split`` named in the store's ``splits``, or an error listing the splits."""
        return split_scans(self.info, split, self.path)

    @property
    def validation(self) -> Validation:
        """Where the store's validation is (:func:`avos.dataset.splits.validation_of` of its splits)."""
        return validation_of(self.info.get("splits", {}))

    def scan_in_view(self, scan: str) -> tuple[list[str], np.ndarray]:
        """A scan's image names and bool [n, 33]: a ground-truth box of the class's group is in the image."""
        s = self.scan_index(scan)
        lo, hi = int(self.offsets[s]), int(self.offsets[s + 1])
        return self.image_names[s], self.in_view[lo * NUM_INSTANCES : hi * NUM_INSTANCES].reshape(-1, NUM_INSTANCES)

    def scan_targets(self, scan: str, in_view: np.ndarray) -> np.ndarray:
        """The class rows a task in ``scan`` may target (``in_view`` is already part of the tables)."""
        return self.present_rows(self.scan_index(scan))

    def shortest_path(self, start: int, row: int) -> int:
        """Fewest actions from global image ``start`` to declaring class ``row`` correctly, -1 if none."""
        return int(self.shortest[start * NUM_INSTANCES + row])


def distances_to_declarable(moves: np.ndarray, declarable: np.ndarray) -> np.ndarray:
    """Int32 [n, C]: fewest moves from each image to one declarable for each class, -1 if unreachable.

    Parameters
    ----------
    moves
        Int [n, 6]: one scan's pose graph in local indices, blocked moves pointing at the image itself.
    declarable
        Bool [n, C].

    A breadth-first search backwards from the declarable images, all classes at once.
    """
    reached = declarable.copy()
    distance = np.where(reached, 0, -1).astype(np.int32)
    frontier, steps = reached, 0
    while frontier.any():
        steps += 1
        frontier = frontier[moves].any(axis=1) & ~reached  # [n, 6, C] → images one move from the frontier
        distance[frontier] = steps
        reached |= frontier
    return distance


def split_scans(info: dict, split: str, where) -> list[str]:
    """The scans of ``split`` in a store's ``store.json`` (``info``), or an error naming ``where`` and the splits."""
    splits = info.get("splits", {})
    if split not in splits:
        raise AvosError(f"{where}: no split {split!r} in store.json; use one of {', '.join(splits) or 'none'}.")
    return list(splits[split])


def expected_settings(config: EnvConfig) -> dict:
    """The store settings an env config asks for (those it leaves unset are not compared)."""
    wanted = {"proposals": config.proposals, "embedding_model": config.embedding_model}
    return {key: value for key, value in wanted.items() if value is not None}


def load_tables(
    store: str | Path, scans: list[str] | None = None, config: EnvConfig | None = None, *, split: str | None = None
) -> SearchTables:
    """Load scans of the feature store folder ``store`` as :class:`SearchTables`.

    Load once and pass the tables to several environments to share them.

    Parameters
    ----------
    store
        The store folder (from ``avos cache-features``).
    scans
        The scans to load; ``None``: the scans of ``split``, or every scan of the store.
    config
        The env settings the store must match, and whether to verify checksums (default: ``EnvConfig()``).
    split
        Load the scans of this split of the store's ``store.json`` (instead of ``scans``).

    Raises
    ------
    AvosError
        If the store's settings differ from ``config``, a scan is missing, or the scans disagree in shape.
    """
    config = config or EnvConfig()
    opened = open_store(store)
    check_env_settings(opened.info, opened.path, config)
    if split is not None:
        if scans is not None:
            raise ValueError("load_tables takes scans or split, not both.")
        scans = split_scans(opened.info, split, opened.path)
    scans = opened.scan_names() if scans is None else scans
    if not scans:
        raise AvosError(f"{opened.path}: no scans to search in; check the split or the task list.")
    available = set(opened.scan_names())
    for scan in scans:
        if scan not in available:
            raise AvosError(f"{opened.path}: no features for scan {scan!r}; {RERUN} for it.")
    features = [opened.scan(scan, verify=config.verify_checksums) for scan in scans]
    for f in features:  # every scan's manifest too, since scans are built (and rebuilt) one by one
        check_settings(f.manifest, expected_settings(config), f.path / "manifest.json")
    return tables_from_features(features, opened.info, Path(opened.path))


def load_validation_tables(store: str | Path, config: EnvConfig | None = None) -> SearchTables:
    """The tables of the scans every choice is made on: the store's validation split, or its training scans when
    it has no validation scans (:attr:`SearchTables.validation` says which)."""
    return load_tables(store, config=config, split=validation_of(open_store(store).splits).split)


def check_env_settings(info: dict, path: Path, config: EnvConfig) -> None:
    """A store's ``store.json`` (``info``) against the env's settings: an error naming the first that differs."""
    for key, want in expected_settings(config).items():
        have = info.get(key, info.get("settings", {}).get(key))
        if have != want:
            raise AvosError(
                f"{Path(path) / 'store.json'}: the store was built with {key}={have!r} but the "
                f"environment expects {want!r}; {RERUN} with {key}={want!r} or change the env setting."
            )


def observation_space(
    embedding_dim: int, embedding_dtype: str = "float32", index_rows: tuple[int, int] | None = None
) -> spaces.Dict:
    """The observation space of both environments for embeddings of width ``embedding_dim``.

    With ``index_rows`` (the row counts of the view and crop tables), ``view`` and ``crop`` are int64 [1] row
    numbers into those tables instead (index observations, :mod:`avos.env.lookup`).
    """
    limit = float(np.finfo(np.float16).max)  # embeddings are stored as float16
    if index_rows is None:
        view = spaces.Box(-limit, limit, (embedding_dim,), embedding_dtype)
        crop = spaces.Box(-limit, limit, (embedding_dim,), embedding_dtype)
    else:
        view, crop = (spaces.Box(0, rows - 1, (1,), np.int64) for rows in index_rows)
    return spaces.Dict(
        {
            "objects": spaces.Box(-1.0, 1.0, (NUM_INSTANCES, 5), np.float32),
            "view": view,
            "crop": crop,
            "allowed": spaces.Box(0.0, 1.0, (NUM_ACTIONS,), np.float32),
        }
    )


def _check_shapes(features: list[ScanFeatures]) -> None:
    dim = features[0].view.shape[1]
    for f in features:
        if f.objects.shape[1:] != (NUM_INSTANCES, 4) or f.moves.shape[1:] != (NUM_ACTIONS - 1,):
            raise AvosError(f"{f.path}: arrays are not shaped for 33 classes and 6 moves; {RERUN}.")
        if f.view.shape[1] != dim or f.crops.shape[1] != dim:
            raise AvosError(
                f"{f.path}: embedding width {f.view.shape[1]} differs from {features[0].scan}'s {dim}; "
                f"{RERUN} so that every scan uses one embedding model."
            )


def tables_from_features(features: list[ScanFeatures], info: dict, path: Path) -> SearchTables:
    """Concatenate scans' features (opened from a store, or built in memory) into :class:`SearchTables`.

    Parameters
    ----------
    features
        The scans, in table order.
    info
        The store's ``store.json`` (its ``splits`` choose training and validation scans; splits that share a scan
        are refused).
    path
        Where the store is, for messages.
    """
    check_disjoint(info.get("splits", {}), Path(path) / "store.json")
    _check_shapes(features)
    sizes = [f.num_images for f in features]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    crop_offsets = np.concatenate([[1], 1 + np.cumsum([len(f.crops) for f in features])]).astype(np.int64)
    next_pose, legal, crop_row, shortest = [], [], [], []
    for s, f in enumerate(features):
        moves = np.asarray(f.moves, dtype=np.int64)
        if moves.min(initial=0) < -1 or moves.max(initial=-1) >= f.num_images:
            raise AvosError(f"{f.path}: moves.npy points outside the scan's {f.num_images} images; {RERUN}.")
        here = np.arange(f.num_images, dtype=np.int64)[:, None]
        exists = np.concatenate([np.ones((f.num_images, 1), bool), moves >= 0], axis=1)
        targets = np.concatenate([here, np.where(moves >= 0, moves, here)], axis=1)
        next_pose.append(targets + offsets[s])
        legal.append(exists)
        index = np.asarray(f.crop_index, dtype=np.int64)
        if index.max(initial=-1) >= len(f.crops):
            raise AvosError(f"{f.path}: crop_index.npy points past the scan's {len(f.crops)} crops; {RERUN}.")
        crop_row.append(np.where(index >= 0, index + crop_offsets[s], 0))
        distance = distances_to_declarable(targets[:, 1:], np.asarray(f.declarable, dtype=bool))
        shortest.append(np.where(distance >= 0, distance + 1, -1))
    dim = features[0].view.shape[1]
    objects = np.zeros((offsets[-1], NUM_INSTANCES, 5), dtype=np.float32)
    objects[:, :, 1:] = np.concatenate([f.objects for f in features])
    legal_all = np.concatenate(legal)
    return SearchTables(
        path=path,
        info=info,
        scans=[f.scan for f in features],
        image_names=[list(f.image_names) for f in features],
        offsets=offsets,
        scan_of=np.repeat(np.arange(len(features), dtype=np.int64), sizes),
        next_pose=np.concatenate(next_pose).reshape(-1),
        legal=legal_all.reshape(-1),
        allowed=legal_all.astype(np.float32),
        objects=objects,
        view=np.ascontiguousarray(np.concatenate([f.view for f in features]), dtype=np.float16),
        crops=np.concatenate([np.zeros((1, dim), np.float16)] + [np.asarray(f.crops, np.float16) for f in features]),
        crop_row=np.concatenate(crop_row).reshape(-1),
        declarable=np.concatenate([f.declarable for f in features]).astype(bool).reshape(-1),
        in_view=np.concatenate([f.in_view for f in features]).astype(bool).reshape(-1),
        top_boxes=np.concatenate([f.top_boxes for f in features]).astype(np.float32),
        positions=np.concatenate([f.positions for f in features]).astype(np.float32),
        headings=np.concatenate([f.headings for f in features]).astype(np.float32),
        shortest=np.concatenate(shortest).astype(np.int32).reshape(-1),
        targets=[f.target_rows() for f in features],
    )
