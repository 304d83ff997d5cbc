"""The report's inputs: output folders of ``avos eval`` and ``avos eval-subtasks``, found by their summary.json.

Each folder holds a ``summary.json`` whose ``protocol`` (search, exploration, approaching, termination) and
``proposals`` (gt, selective-search, file) say which table or figure it feeds, and the ``episodes.csv`` behind
its numbers. A folder without a summary.json of its own is searched for them in its subfolders, so the parent of
several evaluations can be given at once.

A summary written with other intervals than today's (:data:`~avos.evaluation.metrics.INTERVALS`: before they
counted tasks, not repeats) has its results computed again from its episodes.csv, so every report prints today's
intervals. Evaluations of one protocol and proposal type fill one table only when they share their task list,
budget and seed.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from avos import AvosError
from avos.evaluation.metrics import INTERVALS
from avos.evaluation.runner import read_csv
from avos.evaluation.search import summarize_search
from avos.evaluation.subtasks import SUBTASKS
from avos.evaluation.summary import EvaluationSummary, is_evaluation

# paper order: RPN columns first, ground truth last
PROPOSAL_LABELS = {"selective-search": "RPN (selective search)", "file": "Proposals file", "gt": "Ground truth"}
SCENARIO_LABELS = {"test_arrangement": "New object arrangement", "test_apartment": "New apartment"}
DIFFICULTY_ORDER = ("simple", "medium", "hard")
TASK_COLUMNS = ("task", "scan", "object", "start")  # what names a task in an episodes.csv


def task_key(row: dict) -> tuple:
    """The task an episodes.csv row played (its :data:`TASK_COLUMNS`), the key that pairs methods' episodes."""
    return tuple(row.get(c) for c in TASK_COLUMNS)


@dataclass(frozen=True)
class EvalOutput:
    """One evaluation's output folder: its summary and the episodes of the CSV behind it (None when missing)."""

    folder: Path
    summary: EvaluationSummary
    rows: list[dict] | None = field(default=None, compare=False, repr=False)

    @property
    def protocol(self) -> str:
        return self.summary.protocol

    @property
    def proposals(self) -> str:
        return str(self.summary.proposals or "unknown")

    @property
    def methods(self) -> dict:
        return self.summary.methods

    @property
    def csv(self) -> Path | None:
        path = self.folder / "episodes.csv"
        return path if path.is_file() else None

    @property
    def task_list(self) -> tuple | None:
        """The tasks it ran, (index, scan, object, start) each, from its CSV (None without one)."""
        if self.rows is None:
            return None
        return tuple(sorted({tuple(str(r.get(c)) for c in TASK_COLUMNS) for r in self.rows}))


def summarize(protocol: str, rows: Sequence[dict], methods: Sequence[str], budget: int) -> dict:
    """The per-method results that ``protocol``'s evaluation writes into its summary, from its episodes."""
    if protocol == "search":
        return summarize_search(rows, methods)
    return SUBTASKS[protocol].summarize(rows, methods, budget)


def read_output(path: Path) -> EvalOutput:
    """The evaluation whose summary is ``path``, with its episodes; a file that is not one is an error naming the
    key. Results whose intervals are not today's are computed again from the episodes (when their CSV names the
    tasks)."""
    summary = EvaluationSummary.read(path)
    csv = path.parent / "episodes.csv"
    rows = read_csv(csv) if csv.is_file() else None
    if rows and "task" in rows[0] and summary.intervals != INTERVALS:
        methods = summarize(summary.protocol, rows, list(summary.methods), summary.budget)
        summary = dataclasses.replace(summary, intervals=INTERVALS, methods=methods)
    return EvalOutput(path.parent, summary, rows)


def _is_evaluation(path: Path) -> bool:
    try:
        return is_evaluation(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False


def collect_outputs(inputs: Sequence[Path]) -> list[EvalOutput]:
    """Every evaluation in ``inputs`` (folders holding a summary.json, or folders above them), each once, in order.

    Below a folder without a summary.json of its own, summaries that are not evaluations' (a training run's)
    are passed over.

    Raises
    ------
    AvosError
        When a folder does not exist or holds no summary.json.
    """
    if not inputs:
        raise AvosError("no input folders; give the --out folders of `avos eval` / `avos eval-subtasks`.")
    outputs: list[EvalOutput] = []
    known: set[Path] = set()  # a folder given twice (or inside another given one) counts once
    for folder in map(Path, inputs):
        if not folder.is_dir():
            raise AvosError(f"{folder}: no such folder; give the --out folder of `avos eval` or `avos eval-subtasks`.")
        own = folder / "summary.json"
        # below a parent folder, other summaries (a training run's) are passed over
        found = [own] if own.is_file() else [p for p in sorted(folder.rglob("summary.json")) if _is_evaluation(p)]
        if not found:
            raise AvosError(
                f"{folder}: holds no summary.json (nor episodes.csv results) of `avos eval` or "
                "`avos eval-subtasks`, nor do its subfolders; give the folders those commands wrote with --out."
            )
        outputs += [read_output(path) for path in found if path.parent.resolve() not in known]
        known.update(path.parent.resolve() for path in found)
    return outputs


def find_outputs(inputs: Sequence[Path]) -> list[EvalOutput]:
    """The evaluations of :func:`collect_outputs` for one report.

    Raises
    ------
    AvosError
        As :func:`collect_outputs`, and when two evaluations of one protocol and proposal type both hold a method
        (the report could not tell which to show).
    """
    outputs = collect_outputs(inputs)
    seen: dict[tuple[str, str, str], Path] = {}
    for o in outputs:
        for method in o.methods:
            key = (o.protocol, o.proposals, method)
            if key in seen and seen[key] != o.folder:
                raise AvosError(
                    f"{o.folder / 'summary.json'}: method {method!r} ({o.protocol}, {o.proposals} proposals) is "
                    f"also in {seen[key] / 'summary.json'}; give only one of the two folders."
                )
            seen[key] = o.folder
    check_mergeable(outputs)
    return outputs


def _difference(a: EvalOutput, b: EvalOutput) -> list[str]:
    """What differs between two evaluations' task lists, budgets and seeds, in words."""
    out = []
    if a.rows is not None and b.rows is not None:
        same = a.task_list == b.task_list
    else:  # only what the summaries say: the number of tasks and the scenario
        same = (a.summary.tasks, a.summary.scenario) == (b.summary.tasks, b.summary.scenario)
    if not same:
        na, nb = a.summary.tasks, b.summary.tasks
        out.append(f"task list ({na} vs {nb} tasks)" if na != nb else f"task list (other tasks, {na} each)")
    for what in ("budget", "seed"):
        x, y = getattr(a.summary, what), getattr(b.summary, what)
        if x != y:
            out.append(f"{what} ({x} vs {y})")
    return out


def check_mergeable(outputs: Sequence[EvalOutput]) -> None:
    """Refuse evaluations of one protocol and proposal type that differ in task list, budget or seed: one table
    would compare (and bold) methods that did not play the same episodes.

    Raises
    ------
    AvosError
        Naming the two folders and what differs.
    """
    first: dict[tuple[str, str], EvalOutput] = {}
    for o in outputs:
        lead = first.setdefault((o.protocol, o.proposals), o)
        differs = _difference(lead, o)
        if differs:
            raise AvosError(
                f"{lead.folder} and {o.folder}: two {o.protocol} evaluations with {o.proposals} proposals whose "
                f"{', '.join(differs)} differ; report them apart, or evaluate every method on one task list with "
                "one budget and seed."
            )


@dataclass(frozen=True)
class Results:
    """The results of one protocol and proposal type, merged over the evaluations that hold them."""

    protocol: str
    proposals: str
    methods: dict
    sources: list[EvalOutput]

    @property
    def budgets(self) -> list:
        return sorted({o.summary.budget for o in self.sources}, key=str)


def results_of(outputs: Sequence[EvalOutput], protocol: str) -> list[Results]:
    """The results of ``protocol``, one per proposal type, ordered as in the paper (RPN first, GT last)."""
    order = list(PROPOSAL_LABELS)
    mine = [o for o in outputs if o.protocol == protocol]
    types = sorted({o.proposals for o in mine}, key=lambda p: (order.index(p) if p in order else len(order), p))
    merged = []
    for proposals in types:
        sources = [o for o in mine if o.proposals == proposals]
        methods = {m: r for o in sources for m, r in o.methods.items()}
        merged.append(Results(protocol, proposals, methods, sources))
    return merged


def proposal_label(proposals: str) -> str:
    return PROPOSAL_LABELS.get(proposals, proposals)


def difficulty_order(values) -> list[str]:
    """Difficulties simple, medium, hard first, then any others."""
    rank = {d: k for k, d in enumerate(DIFFICULTY_ORDER)}
    return sorted(dict.fromkeys(values), key=lambda d: (rank.get(d, len(rank)), d))


def scenario_order(values) -> list[str]:
    """Scenarios as in the paper: new object arrangement, new apartment, then any others."""
    rank = {s: k for k, s in enumerate(SCENARIO_LABELS)}
    return sorted(dict.fromkeys(values), key=lambda s: (rank.get(s, len(rank)), s))


def scenario_label(scenario: str) -> str:
    return SCENARIO_LABELS.get(scenario, scenario or "(no scenario)")


def difficulty_label(difficulty: str) -> str:
    return difficulty.capitalize() if difficulty else "(unlabelled)"
