"""A method's declaration rule chosen on validation tasks (`avos tune-threshold`).

The threshold baselines declare when the target's top-box confidence exceeds ``threshold``: random + threshold in
the search protocol, the certainty threshold in the termination protocol. The Bayesian planner declares when the
surfaces seen inside the target class's top box hold ``bayesian.declare_mass`` of its belief (0.4, the paper's, by
default), and the agent (``ours:RUN``) when its Q-value for ``declare`` beats every other action's by
``declare_margin`` (0, the plain argmax, by default); both play either protocol, so the one to tune in is asked
for. A fair comparison tunes these values as the agent's config is tuned, on the validation scans only (the store's
held-out validation split, or its training scans when it has none): each candidate runs the method's protocol on
the same fixed validation tasks (:func:`~avos.evaluation.tasks.validation_tasks`), and the best success rate wins.
On a tie the lowest threshold wins, and for the planner's mass and the agent's margin the value nearest the built-in
default (the lower of two equally near). Test scans are never read, so a test result cannot change the choice.

``OUT`` holds ``tasks.csv`` (the validation tasks), one evaluation folder per candidate (``threshold_0.30/``,
``declare_margin_-5.00/``, ``bayesian.declare_mass_0.40/``), ``tuning.json`` (every candidate's result and the
choice), ``baselines.yaml`` (the methods' config with the chosen value, for ``--baselines-config``) and
``tuning.png``. A rerun keeps the candidates already evaluated on the same tasks.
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
    # a planning step costs milliseconds (footprints per scan besides), so fewer candidates, around the paper's 0.4
    "bayesian.declare_mass": (0.2, 0.3, 0.4, 0.5, 0.6, 0.8),
}
# what each setting's candidates may be, as --thresholds' refusal says it
ALLOWED = {
    "threshold": (lambda t: 0.0 <= t <= 1.0, "in [0, 1]"),
    "declare_margin": (math.isfinite, "finite (declare margins, reward units)"),
    "bayesian.declare_mass": (lambda t: 0.0 < t <= 1.0, "in (0, 1] (shares of the planner's belief)"),
}


@dataclass(frozen=True)
class ThresholdChoice:
    """Every candidate's validation result and the chosen value of ``setting`` (``threshold``,
    ``declare_margin`` or ``bayesian.declare_mass``)."""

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


def setting_value(config, setting: str):
    """The value of ``setting`` (a dotted key: ``bayesian.declare_mass``) in ``config``."""
    for key in setting.split("."):
        config = getattr(config, key)
    return config


def with_setting(config, setting: str, value: float):
    """A copy of ``config`` with ``setting`` (a dotted key, its sections copied too) set to ``value``."""
    key, _, rest = setting.partition(".")
    return config.model_copy(update={key: with_setting(getattr(config, key), rest, value) if rest else value})


def tuned_setting(method: str, protocol: str | None = None) -> tuple[str, str]:
    """The setting that tuning ``method`` varies and the protocol that scores it: a threshold baseline's
    ``threshold`` in its own protocol; the Bayesian planner's ``bayesian.declare_mass`` and the agent's
    ``declare_margin`` in ``protocol`` (search or termination).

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
    if method == "bayesian":
        setting = "bayesian.declare_mass"
    else:
        spec = parse_method(method)
        if not spec.is_agent or spec.every_seed:
            raise AvosError(
                f"method {method!r} has no declaration threshold to tune; use one of {', '.join(THRESHOLD_METHODS)}, "
                "bayesian (its declaration mass), or ours:RUN (one run or seed) for the agent's declare margin."
            )
        setting = "declare_margin"
    if protocol not in PROTOCOLS:
        raise AvosError(f"{method}: give --protocol {' or '.join(PROTOCOLS)}: it declares in both.")
    return setting, protocol


def tuning_candidates(setting: str, thresholds: Sequence[float] | None) -> list[float]:
    """The candidates of ``setting``, sorted (None: :data:`DEFAULT_CANDIDATES`).

    Raises
    ------
    AvosError
        For no candidates, or one outside the setting's range (:data:`ALLOWED`).
    """
    candidates = sorted(set(float(t) for t in (DEFAULT_CANDIDATES[setting] if thresholds is None else thresholds)))
    allowed, where = ALLOWED[setting]
    if not candidates or not all(map(allowed, candidates)):
        raise AvosError(f"--thresholds: give one or more values {where} (got {list(thresholds or [])}).")
    return candidates


def grid_edge(candidates: Sequence[float], chosen: float) -> str | None:
    """``"largest"`` or ``"smallest"`` where ``chosen`` is an end of two or more ``candidates`` (the best value may
    then lie beyond the grid), else None."""
    if len(candidates) < 2:
        return None
    return "largest" if chosen == max(candidates) else "smallest" if chosen == min(candidates) else None


def choose(results: dict[float, Rate], setting: str) -> float:
    """The candidate of the best success rate in ``results``; on a tie the lowest threshold, or for the planner's
    mass and the agent's margin the value nearest the built-in default (0.4, the paper's; 0: the plain argmax),
    the lower of two equally near."""
    from avos.baselines import BaselinesConfig

    order = sorted(results)  # max keeps the first of the best: the lowest, or (a stable sort) the lower of two
    if setting != "threshold":
        default = setting_value(BaselinesConfig(), setting)
        order.sort(key=lambda t: round(abs(t - default), 9))  # rounded: 0.3 and 0.5 are as near 0.4 as can be
    return max(order, key=lambda t: results[t].success_rate)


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
        starts that show the target), ``bayesian`` (its declaration mass, in ``protocol``) or the agent
        ``ours:RUN`` (its declare margin, in ``protocol``).
    thresholds
        The candidates (:data:`ALLOWED`): thresholds in [0, 1], declaration masses in (0, 1], or declare margins
        in the env's reward units; None: the defaults (:data:`DEFAULT_CANDIDATES`).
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
        ``search`` or ``termination``: required for the agent and the planner; a threshold baseline has its own.

    Raises
    ------
    AvosError
        For a method without a declaration rule, a protocol it does not run, no candidates, or a candidate
        outside the setting's range.
    """
    from avos.baselines import BaselinesConfig

    setting, protocol = tuned_setting(method, protocol)
    candidates = tuning_candidates(setting, thresholds)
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
        folder, config = candidate_folder(out, t, setting), with_setting(base, setting, t)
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
    chosen = choose(results, setting)
    choice = ThresholdChoice(method, protocol, results, chosen, setting)
    validation = tables.validation
    record = {**choice.to_json(), "store": str(store), "tasks": len(tasks), "seed": seed}
    write_json_atomic(out / "tuning.json", record | {"validation": validation.to_json()})
    scans = "held-out validation scans" if validation.held_out else "training scans (the store has no validation scans)"
    header = f"# {method}'s {setting} chosen on {len(tasks)} validation tasks of the {scans} (avos tune-threshold)\n"
    write_text_atomic(out / "baselines.yaml", header + dump_config(with_setting(base, setting, chosen)))
    from avos.drawing.plots import plot_threshold_tuning

    plot_threshold_tuning(
        [(t, r.success_rate, *r.success_rate_ci) for t, r in results.items()],
        chosen,
        method,
        out / "tuning.png",
        setting,
    )
    return choice
