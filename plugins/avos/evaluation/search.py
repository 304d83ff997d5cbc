"""The search protocol (Tables I and II): episodes of each method over a task list, a per-episode CSV and a
summary per method, scenario and difficulty."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from avos.env import Task
from avos.evaluation.methods import factory_settings, make_method
from avos.evaluation.metrics import INTERVALS, grouped
from avos.evaluation.runner import EpisodeRun, check_tasks, run_episodes, write_csv
from avos.evaluation.summary import EvaluationSummary
from avos.policy import expand_seeds


def summarize_search(rows: Sequence[dict], methods: Sequence[str]) -> dict:
    """Per method: success rate, mean successful length and SPL with intervals, overall, per scenario and
    per difficulty within each scenario (``{"all": ..., "by": {scenario: {"all": ..., "by": {...}}}}``)."""
    return {
        method: grouped(
            [r for r in rows if r["method"] == method], [lambda r: r["scenario"], lambda r: r["difficulty"]]
        )
        for method in methods
    }


def evaluate_search(
    store,
    tasks: Sequence[Task],
    methods: Sequence[str],
    out: Path,
    seed: int = 0,
    repeats_random: int = 10,
    workers: int = 1,
    budget: int = 125,
    factory=make_method,
    where: str = "task list",
    on_progress: Callable[[int, int], None] | None = None,
    batched: bool = True,
    executor: str = "local",
    ray_address: str | None = None,
) -> EvaluationSummary:
    """Run the search protocol and write ``out/episodes.csv`` and ``out/summary.json``; returns the summary.

    Parameters
    ----------
    store
        The feature store folder.
    tasks, where
        The task list and its name for error messages (bad rows are refused before any episode runs).
    methods
        Method names (``ours:RUN``, ``random``, ``random-threshold``, ``bayesian``, ...).
    seed, repeats_random, workers, budget
        Episode seed, repeats of random methods, worker processes, actions per episode.
    factory
        Method name → policy (tests pass their own).
    batched
        Let the trained agent play many episodes at once (the same episodes as one by one, faster).
    executor, ray_address
        Where the shards of episodes run (:func:`avos.parallel.run_units`); the same results either way.
    """
    methods = expand_seeds(methods)
    tables = check_tasks(store, tasks, where)
    run = EpisodeRun(
        tables, list(tasks), list(methods), seed, repeats_random, budget, workers, factory=factory,
        on_progress=on_progress, batched=batched, executor=executor, ray_address=ray_address,
    )  # fmt: skip
    rows = run_episodes(run)
    out = Path(out)
    write_csv(out / "episodes.csv", rows)
    summary = EvaluationSummary(
        "search", str(tables.path), tables.info.get("proposals"), seed, budget, repeats_random, len(tasks),
        baselines_config=factory_settings(factory), intervals=INTERVALS, methods=summarize_search(rows, methods),
    )  # fmt: skip
    summary.write(out / "summary.json")
    return summary
