"""Choosing among training runs (configs) by validation alone (`avos choose`).

Every seed of a run validates on the same tasks of the training scans (``train.validation_tasks``, fixed by
``train.seed``) and writes its result to ``summary.json`` (``training_task_success``: its kept checkpoint replayed on
those tasks at the end). A run's score is the mean of that over its seeds; the chosen run is the best score, the
first given on a tie (list the simpler config first). Nothing here reads a test result, so evaluating on test scans
cannot change a choice.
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
    store: str | None = None  # the feature store it trained and validated on (run.json; None: not recorded)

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
    recorded = run / "run.json"
    store = json.loads(recorded.read_text()).get("store") if recorded.is_file() else None
    return RunValidation(run, seeds, int(summary["kept_seed"]), cfg.train.validation_tasks, cfg.train.seed, store)


def choose_run(runs: Sequence[Path]) -> tuple[RunValidation, list[RunValidation]]:
    """The run with the best mean validation success over its seeds, and every run's results.

    Raises
    ------
    AvosError
        When the runs trained on different feature stores, or validated on different task sets (another
        ``train.validation_tasks`` or ``train.seed``): their scores would not be comparable.
    """
    if not runs:
        raise AvosError("no runs to choose from; give run folders written by `avos train`.")
    results = [run_validation(r) for r in runs]
    stores = {r.store for r in results}
    if len(stores) > 1:
        listed = ", ".join(f"{r.run} ({r.store or 'no store recorded in run.json'})" for r in results)
        raise AvosError(f"the runs trained on different feature stores ({listed}); choose among runs of one store.")
    sets = {(r.validation_tasks, r.validation_seed) for r in results}
    if len(sets) > 1:
        listed = ", ".join(f"{r.run} ({r.validation_tasks} tasks, train.seed {r.validation_seed})" for r in results)
        raise AvosError(f"the runs validated on different tasks ({listed}); train them with the same "
                        "train.validation_tasks and train.seed.")  # fmt: skip
    best = max(results, key=lambda r: r.mean)  # max keeps the first of equals
    return best, results
