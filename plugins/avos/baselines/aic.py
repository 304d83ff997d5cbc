"""AIC: a policy trained only to approach the target so that the classifier grows more certain (docs/guides/task.md,
"Baselines and evaluations").

A small Q-function over where the target's top box is and how big and confident it is: the target's row of
``objects`` is binned (horizontal offset from the centre, height, side, confidence; one extra cell for "no
box"), and each cell holds one value per move (a linear Q on one-hot features). It is trained by fitted Q
iteration on every legal transition of the training scans' pose graphs, for every target present in each
scan: the reward of a move is the rise of the target class's top-box confidence, so ``horizon`` iterations
give the value of approaching over that many actions. At test it takes the best legal move and declares above
``aic_threshold``. Training is exact and deterministic (cell averages, no sampling): the same store gives
the same table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avos import AvosError
from avos.baselines.base import PolicyContext, as_float32, legal_moves, target_confidence, target_row
from avos.env.rules import DECLARE, NUM_ACTIONS
from avos.fileio import atomic_path
from avos.store import FeatureStore

# bin edges of the target's top box: centre x - 0.5, centre y, sqrt(size), confidence
EDGES = (
    np.array([-0.3, -0.1, 0.1, 0.3]),
    np.array([0.4, 0.6]),
    np.array([0.05, 0.1, 0.2, 0.3]),
    np.array([0.2, 0.4, 0.6]),
)
SHAPE = tuple(len(e) + 1 for e in EDGES)
CELLS = int(np.prod(SHAPE)) + 1  # the last cell: the class has no box
MOVES = NUM_ACTIONS - 1
FORMAT = "avos-aic-table-1"


def cells(rows: np.ndarray) -> np.ndarray:
    """Int [K]: the Q-table cell of target rows [K, >= 4] (centre x, centre y, size, confidence as the last
    four columns, so both a store's ``objects`` row and an observation's fit)."""
    cx, cy, size, conf = (rows[:, -4 + j].astype(np.float64) for j in range(4))
    bins = [np.digitize(v, e) for v, e in zip((cx - 0.5, cy, np.sqrt(np.maximum(size, 0)), conf), EDGES, strict=True)]
    return np.where(size >= 0, np.ravel_multi_index(bins, SHAPE), CELLS - 1)


def train_aic(
    store: FeatureStore,
    scans: list[str],
    horizon: int = 10,
    discount: float = 0.9,
    prior_count: float = 1.0,
    on_scan=None,
) -> dict:
    """Fit the AIC table on ``scans`` of ``store`` (the training split's, normally).

    Parameters
    ----------
    store
        The feature store (one proposal type).
    scans
        The scans whose transitions are used.
    horizon
        Fitted Q iterations (the approaching subtask scores 10 actions).
    discount
        Discount of later confidence rises.
    prior_count
        Pseudo-transitions of value 0 in every cell and move, so rare cells stay near 0.
    on_scan
        Called with each scan's name once its transitions are gathered (progress).

    Returns
    -------
    dict
        ``weights`` float [cells, 6] (one column per move), training settings, and the mean best value of
        in-view starts after one iteration and after ``horizon`` (a check that it learnt something).
    """
    if not scans:
        raise AvosError(f"{store.path}: no training scans to train AIC on; check store.json's splits.")
    states, nexts, rewards, legal, starts = [], [], [], [], []
    offset = 0
    for name in scans:
        f = store.scan(name, verify=False)
        n, moves = f.num_images, np.asarray(f.moves)
        stay = np.where(moves >= 0, moves, np.arange(n)[:, None])
        for row in f.target_rows():  # the instances present in the scan, not their look-alikes
            target = np.asarray(f.objects[:, row, :], dtype=np.float64)
            states.append(cells(target))
            nexts.append(offset + stay)
            rewards.append(target[stay, 3] - target[:, 3, None])
            legal.append(moves >= 0)
            starts.append(offset + np.flatnonzero(np.asarray(f.in_view)[:, row]))
            offset += n
        if on_scan:
            on_scan(name)
    if not states:
        raise AvosError(f"{store.path}: the scans {', '.join(scans)} show no objects; AIC has nothing to approach.")
    state, nxt, reward = np.concatenate(states), np.concatenate(nexts), np.concatenate(rewards)
    ok, start = np.concatenate(legal), np.concatenate(starts)
    counts = np.stack([np.bincount(state[ok[:, a]], minlength=CELLS) for a in range(MOVES)], axis=1)
    q = np.zeros((CELLS, MOVES))
    values = []
    for _ in range(horizon):
        best = np.where(ok, q[state], -np.inf).max(axis=1)
        target = reward + discount * best[nxt]
        sums = np.stack([np.bincount(state[ok[:, a]], target[ok[:, a], a], CELLS) for a in range(MOVES)], axis=1)
        q = sums / (counts + prior_count)
        values.append(float(np.where(ok, q[state], -np.inf).max(axis=1)[start].mean()))
    return {
        "format": FORMAT,
        "weights": q,
        "horizon": horizon,
        "discount": discount,
        "prior_count": prior_count,
        "scans": list(scans),
        "proposals": store.proposals,
        "value_first": values[0],
        "value_last": values[-1],
        "transitions": int(ok.sum()),
    }


def save_aic(path: str | Path, trained: dict) -> None:
    """Write :func:`train_aic`'s result as an ``.npz`` file, atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in trained.items()})


def load_aic(path: str | Path) -> np.ndarray:
    """The Q-table [cells, 6] of an ``avos train-aic`` file, or an error saying how to make one."""
    path = Path(path)
    if not path.is_file():
        raise AvosError(f"{path}: AIC weights not found; train them with `avos train-aic --store DIR --out {path}`.")
    try:
        with np.load(path) as data:
            fmt, weights = str(data["format"]), np.asarray(data["weights"], dtype=np.float64)
    except (OSError, ValueError, KeyError):
        raise AvosError(f"{path}: not an AIC weights file; train it again with `avos train-aic`.") from None
    if fmt != FORMAT or weights.shape != (CELLS, MOVES):
        raise AvosError(f"{path}: AIC weights of another format ({fmt}); train them again with `avos train-aic`.")
    return weights


class AicPolicy:
    """The trained approach policy (``config.aic_weights``); declares when the target's confidence is above
    ``aic_threshold``, otherwise takes the legal move of highest Q (the first on a tie)."""

    name = "aic"

    def __init__(self, context: PolicyContext):
        if context.config.aic_weights is None:
            raise AvosError("method aic needs weights: train them with `avos train-aic` and set aic_weights.")
        self.weights = load_aic(context.config.aic_weights)
        self.threshold = as_float32(context.config.aic_threshold)

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: dict, info: dict) -> int:
        if self.wants_to_declare(obs, info):
            return DECLARE
        q = self.weights[cells(np.asarray(obs["objects"])[target_row(info)][None])[0]]
        moves = legal_moves(obs)
        return int(moves[np.argmax(q[moves - 1])])

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return target_confidence(obs, info) > self.threshold
