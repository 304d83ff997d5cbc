"""A baseline's declaration threshold chosen on validation tasks of the training scans (`avos tune-threshold`).

The threshold baselines declare when the target's top-box confidence exceeds ``threshold``: random + threshold in
the search protocol, the certainty threshold in the termination protocol. A fair comparison tunes that value as
the agent's config is tuned, on the training scans only: each candidate runs the baseline's own protocol on the
same fixed validation tasks (:func:`~avos.evaluation.tasks.validation_tasks`), and the best success rate wins (the
lowest threshold on a tie). Test scans are never read, so a test result cannot change the choice.

``OUT`` holds ``tasks.csv`` (the validation tasks), one evaluation folder per candidate (``threshold_0.30/``),
``tuning.json`` (every candidate's result and the choice), ``baselines.yaml`` (the baselines' config with the
chosen threshold, for ``--baselines-config``) and ``tuning.png``. A rerun keeps the candidates already evaluated
on the same tasks.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from avos import AvosError
from avos.config import dump_config
from avos.env import load_tables
from avos.evaluation.methods import MethodFactory
from avos.evaluation.metrics import Rate
from avos.evaluation.names import THRESHOLD_METHODS
from avos.evaluation.search import evaluate_search
from avos.evaluation.subtasks import evaluate_subtask
from avos.evaluation.summary import EvaluationSummary
from avos.evaluation.tasks import read_tasks, validation_tasks, write_tasks
from avos.fileio import write_json_atomic, write_text_atomic


@dataclass(frozen=True)
class ThresholdChoice:
    """Every candidate's validation result and the chosen threshold."""

    method: str
    protocol: str
    results: dict[float, Rate]
    chosen: float

    def to_json(self) -> dict:
        return {
            "method": self.method,
            "protocol": self.protocol,
            "chosen": self.chosen,
            "candidates": [{"threshold": t, **r.to_json()} for t, r in self.results.items()],
        }


def candidate_folder(out: Path, threshold: float) -> Path:
    return out / f"threshold_{threshold:.2f}"


def _same_tasks(path: Path, tasks: list) -> bool:
    return path.is_file() and read_tasks(path) == tasks


def tune_threshold(
    store,
    method: str,
    thresholds: Sequence[float],
    out: Path,
    baselines=None,
    count: int = 1000,
    seed: int = 0,
    repeats_random: int = 10,
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    on_candidate: Callable[[float, Rate], None] | None = None,
) -> ThresholdChoice:
    """Evaluate ``method`` at each threshold on validation tasks of the training scans and keep the best.

    Parameters
    ----------
    store
        The feature store folder (its ``train`` split is read, nothing else).
    method
        ``random-threshold`` (search protocol, search tasks) or ``certainty-threshold`` (termination protocol,
        starts that show the target).
    thresholds
        The candidates, each in [0, 1].
    out
        The output folder (see the module docstring).
    baselines
        The baselines' other settings (:class:`~avos.baselines.BaselinesConfig`); None: the defaults.
    count, seed
        Validation tasks and the seed of their draw (``train.validation_tasks`` and ``train.seed`` of the
        agents compared draw the same search tasks).
    repeats_random, workers, executor, ray_address
        As for :func:`~avos.evaluation.search.evaluate_search`; the episodes' seed is ``seed`` too.
    on_candidate
        Called with each candidate's threshold and result as it is known.

    Raises
    ------
    AvosError
        For a method without a threshold, no candidates, or a candidate outside [0, 1].
    """
    from avos.baselines import BaselinesConfig

    if method not in THRESHOLD_METHODS:
        raise AvosError(
            f"method {method!r} has no declaration threshold to tune; use one of {', '.join(THRESHOLD_METHODS)}."
        )
    candidates = sorted(set(float(t) for t in thresholds))
    if not candidates or not all(0.0 <= t <= 1.0 for t in candidates):
        raise AvosError(f"--thresholds: give one or more values in [0, 1] (got {list(thresholds)}).")
    protocol = THRESHOLD_METHODS[method]
    kind = "search" if protocol == "search" else "approach"  # termination runs on starts that show the target
    base = baselines or BaselinesConfig()
    out = Path(out)
    tasks = validation_tasks(load_tables(store, split="train"), count, seed, kind)
    if not _same_tasks(out / "tasks.csv", tasks):  # the candidates found there ran other tasks: not comparable
        for folder in out.glob("threshold_*"):
            shutil.rmtree(folder)
        write_tasks(out / "tasks.csv", tasks)
    results = {}
    for t in candidates:
        folder, config = candidate_folder(out, t), base.model_copy(update={"threshold": t})
        done = EvaluationSummary.read(folder / "summary.json") if (folder / "summary.json").is_file() else None
        # a candidate is kept only when it ran with these settings (and, above, these tasks)
        if not (done and (done.seed, done.repeats_random, done.baselines_config)
                == (seed, repeats_random, config.model_dump(mode="json"))):  # fmt: skip
            settings = dict(store=store, tasks=tasks, methods=[method], out=folder, seed=seed, workers=workers,
                            repeats_random=repeats_random, factory=MethodFactory(config), where=str(out / "tasks.csv"),
                            executor=executor, ray_address=ray_address)  # fmt: skip
            if protocol == "search":
                evaluate_search(**settings)
            else:
                evaluate_subtask(protocol, **settings)
        results[t] = Rate.from_json(EvaluationSummary.read(folder / "summary.json").methods[method]["all"])
        if on_candidate:
            on_candidate(t, results[t])
    chosen = max(candidates, key=lambda t: results[t].success_rate)  # max keeps the first (lowest) of equals
    choice = ThresholdChoice(method, protocol, results, chosen)
    write_json_atomic(out / "tuning.json", {**choice.to_json(), "store": str(store), "tasks": len(tasks), "seed": seed})
    header = (
        f"# {method}'s threshold chosen on {len(tasks)} validation tasks of the training scans (avos tune-threshold)\n"
    )
    write_text_atomic(out / "baselines.yaml", header + dump_config(base.model_copy(update={"threshold": chosen})))
    from avos.drawing.plots import plot_threshold_tuning

    plot_threshold_tuning(
        [(t, r.success_rate, *r.success_rate_ci) for t, r in results.items()], chosen, method, out / "tuning.png"
    )
    return choice
