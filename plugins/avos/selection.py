"""Choosing among training runs (configs) by validation alone (`avos choose`).

Every seed of a run validates on the same tasks of the store's validation scans (``train.validation_tasks``, fixed
by ``train.seed``; the held-out validation split, or the training scans of a store without one) and writes its result
to ``summary.json`` (``training_task_success``: its kept checkpoint replayed on those tasks at the end). A run's score
is the mean of that over its seeds; the chosen run is the best score, the first given on a tie (list the simpler
config first). Runs are only compared when they validated on the same tasks of the same features: the same
validation scans of stores built alike (``run.json``'s ``validation``; runs from before it: the same store). Runs on
worlds of different sizes that share their validation scans and classifier are compared. Nothing here reads a test
result, so evaluating on test scans cannot change a choice.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from avos import AvosError
from avos.config import load_config


@dataclass(frozen=True)
class RunValidation:
    """A run's validation results: each seed's (kept checkpoint) and their mean."""

    run: Path
    seeds: dict[int, float]
    kept_seed: int
    validation_tasks: int
    validation_seed: int
    validation: dict  # run.json's: split, scans, features_sha256 (a run from before it: its store)

    @property
    def mean(self) -> float:
        return sum(self.seeds.values()) / len(self.seeds)


def run_validation(run: Path) -> RunValidation:
    """Read a finished run's validation results from its ``summary.json``, ``config.yaml`` and ``run.json``."""
    from avos.training import TrainConfig

    run = Path(run)
    path = run / "summary.json"
    if not path.is_file():
        raise AvosError(f"{path}: no summary; the run has not finished (`avos train --resume {run}`).")
    summary = json.loads(path.read_text())
    cfg = load_config(TrainConfig, run / "config.yaml")
    seeds = {int(r["seed"]): float(r["training_task_success"]) for r in summary["seeds"]}
    recorded = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {}
    validation = recorded.get("validation", {"split": "train", "store": recorded.get("store")})
    return RunValidation(run, seeds, int(summary["kept_seed"]), cfg.train.validation_tasks, cfg.train.seed,
                         validation)  # fmt: skip


def choose_run(runs: Sequence[Path]) -> tuple[RunValidation, list[RunValidation]]:
    """The run with the best mean validation success over its seeds, and every run's results.

    Raises
    ------
    AvosError
        When the runs validated on different task sets (another ``train.validation_tasks`` or ``train.seed``, or
        other validation features): their scores would not be comparable.
    """
    if not runs:
        raise AvosError("no runs to choose from; give run folders written by `avos train`.")
    results = [run_validation(r) for r in runs]
    sets = {(r.validation_tasks, r.validation_seed) for r in results}
    if len(sets) > 1:
        listed = ", ".join(f"{r.run} ({r.validation_tasks} tasks, train.seed {r.validation_seed})" for r in results)
        raise AvosError(f"the runs validated on different tasks ({listed}); train them with the same "
                        "train.validation_tasks and train.seed.")  # fmt: skip
    if len({json.dumps(r.validation, sort_keys=True) for r in results}) > 1:
        listed = ", ".join(f"{r.run} ({r.validation['split']} scans)" for r in results)
        raise AvosError(f"the runs validated on different scans or features ({listed}, see each run.json's "
                        "validation); train them on one store, or on stores sharing its validation scans.")  # fmt: skip
    best = max(results, key=lambda r: r.mean)  # max keeps the first of equals
    return best, results
