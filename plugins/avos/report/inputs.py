"""The report's inputs: output folders of ``avos eval`` and ``avos eval-subtasks``, found by their summary.json.

Each folder holds a ``summary.json`` whose ``protocol`` (search, exploration, approaching, termination) and
``proposals`` (gt, selective-search, file) say which table or figure it feeds, and the ``episodes.csv`` behind
its numbers. A folder without a summary.json of its own is searched for them in its subfolders, so the parent of
several evaluations can be given at once.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from avos import AvosError
from avos.evaluation.summary import EvaluationSummary, is_evaluation

# paper order: RPN columns first, ground truth last
PROPOSAL_LABELS = {"selective-search": "RPN (selective search)", "file": "Proposals file", "gt": "Ground truth"}
SCENARIO_LABELS = {"test_arrangement": "New object arrangement", "test_apartment": "New apartment"}
DIFFICULTY_ORDER = ("simple", "medium", "hard")


@dataclass(frozen=True)
class EvalOutput:
    """One evaluation's output folder: its summary and the CSV behind it (None when missing)."""

    folder: Path
    summary: EvaluationSummary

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


def read_output(path: Path) -> EvalOutput:
    """The evaluation whose summary is ``path``; a file that is not one is an error naming the key."""
    return EvalOutput(path.parent, EvaluationSummary.read(path))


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
    return outputs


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
