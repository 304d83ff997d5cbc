"""One schema for what every evaluation writes to ``summary.json`` and what the report and the CLI read back.

:class:`EvaluationSummary` is the file: which protocol, store, proposals, seed, budget and tasks, the baselines'
settings, and per method the protocol's results, built from the typed results of :mod:`avos.evaluation.metrics`:
every success rate is a :class:`~avos.evaluation.metrics.Rate` (``episodes``, ``success_rate``,
``success_rate_ci``) whichever protocol wrote it, a search group a :class:`~avos.evaluation.metrics.SearchStats`,
an approaching curve a :class:`~avos.evaluation.metrics.ConfidenceCurve`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from avos import AvosError
from avos.fileio import write_json_atomic

PROTOCOLS = ("search", "exploration", "approaching", "termination")


@dataclass(frozen=True)
class EvaluationSummary:
    """An evaluation's ``summary.json``.

    Attributes
    ----------
    protocol
        One of :data:`PROTOCOLS`.
    store, proposals
        The feature store evaluated on and its proposal type.
    seed, budget, repeats_random, tasks
        The evaluation's seed, episode budget, repeats of random methods and number of tasks.
    methods
        Method id → the protocol's results (search: :func:`~avos.evaluation.metrics.grouped` summaries;
        subtasks: see :mod:`avos.evaluation.subtasks`).
    baselines_config
        The baselines' resolved settings (None when a custom factory built the methods).
    scenario
        The split the subtasks ran on (None: all tasks; search evaluations report every scenario).
    intervals
        How each interval is computed (:data:`avos.evaluation.metrics.INTERVALS`; a report recomputes the results
        of a summary whose ``intervals`` differ from it from its episodes.csv).
    """

    protocol: str
    store: str
    proposals: str | None
    seed: int
    budget: int
    repeats_random: int
    tasks: int
    baselines_config: dict | None = None
    scenario: str | None = None
    intervals: dict | None = None
    methods: dict = field(default_factory=dict)

    def write(self, path: Path) -> None:
        """Write the summary atomically as JSON."""
        write_json_atomic(path, dataclasses.asdict(self))

    @classmethod
    def read(cls, path: Path) -> EvaluationSummary:
        """The summary in ``path``; a file that is not one is an error naming the key and what to do."""
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise AvosError(f"{path}: not a readable JSON file ({exc}); rerun the evaluation that wrote it.") from None
        if not is_evaluation(data):
            got = data.get("protocol") if isinstance(data, dict) else None
            raise AvosError(
                f"{path}: key 'protocol' is {got!r}, not one of {', '.join(PROTOCOLS)}; give the output folder of "
                "`avos eval` or `avos eval-subtasks`."
            )
        if not isinstance(data.get("methods"), dict) or not data["methods"]:
            raise AvosError(f"{path}: key 'methods' holds no results; rerun the evaluation that wrote it.")
        fields = [f.name for f in dataclasses.fields(cls)]
        missing = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING and f.name not in data]
        if missing:
            raise AvosError(f"{path}: key {missing[0]!r} is missing; rerun the evaluation that wrote it.")
        return cls(**{k: data[k] for k in fields if k in data})


def is_evaluation(data: object) -> bool:
    """Whether parsed JSON is an evaluation's summary (a training run's summary.json is not)."""
    return isinstance(data, dict) and data.get("protocol") in PROTOCOLS
