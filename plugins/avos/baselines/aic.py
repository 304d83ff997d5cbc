"""AIC: a policy trained only to approach the target so that the classifier grows more certain (SPEC §5).

A linear Q-function over a few features of the target's row of ``objects`` (where its top box is, how big,
how confident) and the ``allowed`` moves, one weight vector per move. It is trained by fitted Q iteration on
every transition of the training scans' pose graphs, for every target present in each scan: the reward of a
move is the rise of the target class's top-box confidence, so ``horizon`` iterations give the value of
approaching over that many actions. At test it takes the best legal move and declares above ``aic_threshold``.
Training is exact and deterministic (least squares, no sampling): the same store gives the same weights.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avos import AvosError
from avos.baselines.base import PolicyContext, as_float32, legal_moves, target_confidence, target_row
from avos.env.rules import DECLARE, NUM_ACTIONS
from avos.fileio import atomic_path
from avos.store import FeatureStore

FEATURE_NAMES = (
    "bias", "box", "dx", "|dx|", "dy", "side", "conf", "dx*side", "|dx|*side", "side^2", "conf^2", "conf*side",
    "dx*conf", *(f"allowed_{a}" for a in range(1, NUM_ACTIONS)),
)  # fmt: skip
MOVES = NUM_ACTIONS - 1
FORMAT = "avos-aic-linear-q-1"


def features(rows: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Float [K, F] features of target rows [K, >= 4] (centre x, centre y, size, confidence as the last four
    columns of an ``objects`` row) and ``allowed`` [K, 7]."""
    cx, cy, size, conf = (rows[:, -4 + j].astype(np.float64) for j in range(4))
    box = (size >= 0).astype(np.float64)
    dx, dy, side = box * (cx - 0.5), box * (cy - 0.5), box * np.sqrt(np.maximum(size, 0.0))
    conf = box * conf
    cols = [np.ones_like(box), box, dx, np.abs(dx), dy, side, conf, dx * side, np.abs(dx) * side, side**2,
            conf**2, conf * side, dx * conf]  # fmt: skip
    return np.column_stack([*cols, allowed[:, 1:].astype(np.float64)])


def train_aic(
    store: FeatureStore,
    scans: list[str],
    horizon: int = 10,
    discount: float = 0.9,
    ridge: float = 1e-3,
    on_scan=None,
) -> dict:
    """Fit the AIC weights on ``scans`` of ``store`` (the training split's, normally).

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
    ridge
        L2 penalty of the least-squares fits.
    on_scan
        Called with each scan's name once its transitions are gathered (progress).

    Returns
    -------
    dict
        ``weights`` float [F, 6] (one column per move), ``feature_names``, training settings and the mean
        one-step and ``horizon``-step values of in-view starts (a check that it learnt something).
    """
    if not scans:
        raise AvosError(f"{store.path}: no training scans to train AIC on; check store.json's splits.")
    phis, nexts, rewards, legal, starts = [], [], [], [], []
    offset = 0
    for name in scans:
        f = store.scan(name, verify=False)
        n = f.num_images
        targets = np.flatnonzero(np.asarray(f.in_view).any(axis=0))
        allowed = np.column_stack([np.ones(n), np.asarray(f.moves) >= 0])
        moves = np.where(np.asarray(f.moves) >= 0, np.asarray(f.moves), np.arange(n)[:, None])
        for row in targets:
            target = np.asarray(f.objects[:, row, :], dtype=np.float64)
            phis.append(features(target, allowed))
            nexts.append(offset + moves)
            rewards.append(target[moves, 3] - target[:, 3, None])
            legal.append(allowed[:, 1:] > 0)
            starts.append(offset + np.flatnonzero(np.asarray(f.in_view)[:, row]))
            offset += n
        if on_scan:
            on_scan(name)
    if not phis:
        raise AvosError(f"{store.path}: the scans {', '.join(scans)} show no objects; AIC has nothing to approach.")
    phi, nxt, reward = np.concatenate(phis), np.concatenate(nexts), np.concatenate(rewards)
    ok, start = np.concatenate(legal), np.concatenate(starts)
    gram = phi.T @ phi + ridge * len(phi) * np.eye(phi.shape[1])
    weights = np.zeros((phi.shape[1], MOVES))
    values = []
    for _ in range(horizon):
        q = np.where(ok, phi @ weights, -np.inf)
        best = q.max(axis=1)
        target = reward + discount * best[nxt]
        weights = np.linalg.solve(gram, phi.T @ target)  # one least-squares fit per move, same design matrix
        values.append(float(np.where(ok, phi @ weights, -np.inf).max(axis=1)[start].mean()))
    return {
        "format": FORMAT,
        "weights": weights,
        "feature_names": list(FEATURE_NAMES),
        "horizon": horizon,
        "discount": discount,
        "ridge": ridge,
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
    """The weights [F, 6] of an ``avos train-aic`` file, or an error saying how to make one."""
    path = Path(path)
    if not path.is_file():
        raise AvosError(f"{path}: AIC weights not found; train them with `avos train-aic --store DIR --out {path}`.")
    try:
        with np.load(path) as data:
            fmt, weights = str(data["format"]), np.asarray(data["weights"], dtype=np.float64)
    except (OSError, ValueError, KeyError):
        raise AvosError(f"{path}: not an AIC weights file; train it again with `avos train-aic`.") from None
    if fmt != FORMAT or weights.shape != (len(FEATURE_NAMES), MOVES):
        raise AvosError(f"{path}: AIC weights of another format ({fmt}); train them again with `avos train-aic`.")
    return weights


class AicPolicy:
    """The trained approach policy (``config.aic_weights``); declares when the target's confidence is above
    ``aic_threshold``, otherwise takes the legal move of highest Q."""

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
        row = np.asarray(obs["objects"], dtype=np.float64)[target_row(info)][None]
        q = (features(row, np.asarray(obs["allowed"])[None]) @ self.weights)[0]
        moves = legal_moves(obs)
        return int(moves[np.argmax(q[moves - 1])])

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return target_confidence(obs, info) > self.threshold
