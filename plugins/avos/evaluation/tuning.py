"""A method's declaration rule chosen on validation tasks (`avos tune-threshold`).

The threshold baselines declare when the target's top-box confidence exceeds ``threshold``: random + threshold in
the search protocol, the certainty threshold in the termination protocol. The agent (``ours:RUN``) declares when
its Q-value for ``declare`` beats every other action's by ``declare_margin`` (0, the plain argmax, by default), in
whichever protocol is asked for. A fair comparison tunes these values as the agent's config is tuned, on the
validation scans only (the store's held-out validation split, or its training scans when it has none): each
candidate runs the method's protocol on the same fixed validation tasks
(:func:`~avos.evaluation.tasks.validation_tasks`), and the best success rate wins (on a tie the lowest threshold,
or the margin nearest 0). Test scans are never read, so a test result cannot change the choice.

``OUT`` holds ``tasks.csv`` (the validation tasks), one evaluation folder per candidate (``threshold_0.30/``,
``declare_margin_-5.00/``), ``tuning.json`` (every candidate's result and the choice), ``baselines.yaml`` (the
methods' config with the chosen value, for ``--baselines-config``) and ``tuning.png``. A rerun keeps the candidates
already evaluated on the same tasks.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from avos import AvosError
from avos.config import dump_config
from avos.env import load_validation_tables
from avos.evaluation.methods import MethodFactory
from avos.evaluation.metrics import Rate
from avos.evaluation.names import THRESHOLD_METHODS
from avos.evaluation.search import evaluate_search
from avos.evaluation.subtasks import evaluate_subtask
from avos.evaluation.summary import EvaluationSummary
from avos.evaluation.tasks import read_tasks, validation_tasks, write_tasks
from avos.fileio import write_json_atomic, write_text_atomic
from avos.policy import parse_method

PROTOCOLS = ("search", "termination")
DEFAULT_CANDIDATES = {
    "threshold": (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
    "declare_margin": (-20.0, -10.0, -5.0, -2.5, 0.0, 2.5, 5.0, 10.0, 20.0),  # reward units: ±50 for declaring
}


@dataclass(frozen=True)
class ThresholdChoice:
    """Every candidate's validation result and the chosen value of ``setting`` (``threshold`` or
    ``declare_margin``)."""

    method: str
    protocol: str
    results: dict[float, Rate]
    chosen: float
    setting: str = "threshold"

    def to_json(self) -> dict:
        return {
            "method": self.method,
            "protocol": self.protocol,
            "setting": self.setting,
            "chosen": self.chosen,
            "candidates": [{self.setting: t, **r.to_json()} for t, r in self.results.items()],
        }


def candidate_folder(out: Path, value: float, setting: str = "threshold") -> Path:
    return out / f"{setting}_{value:.2f}"


def tuned_setting(method: str, protocol: str | None = None) -> tuple[str, str]:
    """The setting that tuning ``method`` varies and the protocol that scores it: a threshold baseline's
    ``threshold`` in its own protocol, the agent's ``declare_margin`` in ``protocol`` (search or termination).

    Raises
    ------
    AvosError
        For a method with no declaration rule to tune, or a protocol it does not run.
    """
    if method in THRESHOLD_METHODS:
        own = THRESHOLD_METHODS[method]
        if protocol not in (None, own):
            raise AvosError(f"--protocol {protocol}: {method}'s threshold is tuned in the {own} protocol; drop it.")
        return "threshold", own
    spec = parse_method(method)
    if not spec.is_agent or spec.every_seed:
        raise AvosError(
            f"method {method!r} has no declaration threshold to tune; use one of {', '.join(THRESHOLD_METHODS)}, "
            "or ours:RUN (one run or seed) for the agent's declare margin."
        )
    if protocol not in PROTOCOLS:
        raise AvosError(f"{method}: give --protocol {' or '.join(PROTOCOLS)}: the agent plays both.")
    return "declare_margin", protocol


def _same_tasks(path: Path, tasks: list) -> bool:
    return path.is_file() and read_tasks(path) == tasks


def tune_threshold(
    store,
    method: str,
    thresholds: Sequence[float] | None,
    out: Path,
    baselines=None,
    count: int = 1000,
    seed: int = 0,
    repeats_random: int = 10,
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    on_candidate: Callable[[float, Rate], None] | None = None,
    protocol: str | None = None,
) -> ThresholdChoice:
    """Evaluate ``method`` at each candidate on the validation tasks and keep the best.

    Parameters
    ----------
    store
        The feature store folder (its validation scans are read, nothing else: ``tuning.json``'s ``validation``
        says which).
    method
        ``random-threshold`` (search protocol, search tasks), ``certainty-threshold`` (termination protocol,
        starts that show the target), or the agent ``ours:RUN`` (its declare margin, in ``protocol``).
    thresholds
        The candidates: thresholds in [0, 1], or declare margins in the env's reward units; None: the defaults
        (:data:`DEFAULT_CANDIDATES`).
    out
        The output folder (see the module docstring).
    baselines
        The methods' other settings (:class:`~avos.baselines.BaselinesConfig`); None: the defaults. The written
        ``baselines.yaml`` is these with the chosen value, so tunings chain (the certainty threshold's, then the
        agent's margin in the same protocol).
    count, seed
        Validation tasks and the seed of their draw (``train.validation_tasks`` and ``train.seed`` of the
        agents compared draw the same search tasks).
    repeats_random, workers, executor, ray_address
        As for :func:`~avos.evaluation.search.evaluate_search`; the episodes' seed is ``seed`` too.
    on_candidate
        Called with each candidate's value and result as it is known.
    protocol
        ``search`` or ``termination``: required for the agent; a threshold baseline has its own.

    Raises
    ------
    AvosError
        For a method without a declaration rule, a protocol it does not run, no candidates, or a threshold
        outside [0, 1].
    """
    from avos.baselines import BaselinesConfig

    setting, protocol = tuned_setting(method, protocol)
    candidates = sorted(set(float(t) for t in (DEFAULT_CANDIDATES[setting] if thresholds is None else thresholds)))
    allowed = (lambda t: 0.0 <= t <= 1.0) if setting == "threshold" else math.isfinite
    if not candidates or not all(map(allowed, candidates)):
        where = "in [0, 1]" if setting == "threshold" else "finite (declare margins, reward units)"
        raise AvosError(f"--thresholds: give one or more values {where} (got {list(thresholds or [])}).")
    kind = "search" if protocol == "search" else "approach"  # termination runs on starts that show the target
    base = baselines or BaselinesConfig()
    out = Path(out)
    tables = load_validation_tables(store)
    tasks = validation_tasks(tables, count, seed, kind)
    if not _same_tasks(out / "tasks.csv", tasks):  # the candidates found there ran other tasks: not comparable
        for folder in out.glob(f"{setting}_*"):
            shutil.rmtree(folder)
        write_tasks(out / "tasks.csv", tasks)
    results = {}
    for t in candidates:
        folder, config = candidate_folder(out, t, setting), base.model_copy(update={setting: t})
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
    # on a tie the first of this order wins: the lowest threshold, the margin nearest the plain argmax
    order = sorted(candidates, key=abs) if setting == "declare_margin" else candidates
    chosen = max(order, key=lambda t: results[t].success_rate)
    choice = ThresholdChoice(method, protocol, results, chosen, setting)
    validation = tables.validation
    record = {**choice.to_json(), "store": str(store), "tasks": len(tasks), "seed": seed}
    write_json_atomic(out / "tuning.json", record | {"validation": validation.to_json()})
    scans = "held-out validation scans" if validation.held_out else "training scans (the store has no validation scans)"
    header = f"# {method}'s {setting} chosen on {len(tasks)} validation tasks of the {scans} (avos tune-threshold)\n"
    write_text_atomic(out / "baselines.yaml", header + dump_config(base.model_copy(update={setting: chosen})))
    from avos.drawing.plots import plot_threshold_tuning

    plot_threshold_tuning(
        [(t, r.success_rate, *r.success_rate_ci) for t, r in results.items()],
        chosen,
        method,
        out / "tuning.png",
        setting,
    )
    return choice
