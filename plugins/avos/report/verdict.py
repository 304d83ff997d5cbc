"""The report's opening lines: for each table, the agent against every baseline in each of its cells.

A cell is one column of success rates the table compares (a :class:`~avos.report.tables.Contest`). The verdict
gives the difference "ours − baseline" with a 95% interval, for the best baseline of the cell first and then for
each other one: a paired bootstrap over the tasks when both
methods ran the same tasks and the per-episode CSVs say which (their ``task`` column); otherwise Newcombe's
interval for a difference of two independent rates, from the two rates' Wilson intervals. The agent is better
(or worse) in a cell when the whole interval lies above (below) zero.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos.evaluation.names import method_label
from avos.policy import parse_method
from avos.report.tables import Contest, Table, fmt_rate

BOOTSTRAP_DRAWS = 2000
TASK_COLUMNS = ("task", "scan", "object", "start")  # what names a task in an episodes.csv
PAIRED = "paired bootstrap over {n} tasks"
UNPAIRED = "Newcombe's interval from the two rates' Wilson intervals, unpaired"


@dataclass(frozen=True)
class Difference:
    """``ours − baseline`` in one cell: the rates, the difference and its 95% interval (None: too few tasks)."""

    label: str
    ours: str
    baseline: str
    ours_rate: float
    baseline_rate: float
    interval: tuple[float, float] | None
    method: str  # how the interval was computed
    best: bool = True  # the baseline is the cell's best

    @property
    def difference(self) -> float:
        return self.ours_rate - self.baseline_rate

    @property
    def outcome(self) -> str:
        """The cell's outcome: better, worse or no clear difference (the interval holds zero, or there is none)."""
        if self.interval is not None and self.interval[0] > 0:
            return "better"
        if self.interval is not None and self.interval[1] < 0:
            return "worse"
        return "no clear difference"


def fmt_signed(x: float) -> str:
    """A difference of rates as in the tables, signed: ``+.094``, ``−.094``, ``.000``."""
    text = fmt_rate(abs(x))
    return text if text == ".000" else ("+" if x > 0 else "−") + text


def paired_bootstrap(ours: np.ndarray, baseline: np.ndarray, seed: int = 0) -> tuple[float, float] | None:
    """The 95% percentile interval of the mean of ``ours − baseline`` over tasks, resampling tasks.

    Parameters
    ----------
    ours, baseline
        Float [n]: each task's success (averaged over its repeats) for the two methods, task by task.
    seed
        Fixes the resampling, so a report is the same every time.

    Returns
    -------
    tuple of float or None
        (low, high), or None for fewer than two tasks.
    """
    d = np.asarray(ours, dtype=float) - np.asarray(baseline, dtype=float)
    if len(d) < 2:
        return None
    draws = np.random.default_rng(seed).integers(0, len(d), size=(BOOTSTRAP_DRAWS, len(d)))
    means = d[draws].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def newcombe_interval(p1: float, ci1: Sequence, p2: float, ci2: Sequence) -> tuple[float, float] | None:
    """Newcombe's hybrid score interval of ``p1 − p2`` from the two rates' intervals (None when one is
    missing)."""
    if any(x is None or x != x for x in (*ci1, *ci2)):
        return None
    (l1, u1), (l2, u2) = ci1, ci2
    d = p1 - p2
    return d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


class EpisodeData:
    """Per-task successes read from the contests' episodes.csv files (each file read once)."""

    def __init__(self) -> None:
        self._rows: dict[Path, list[dict]] = {}

    def rows(self, path: Path) -> list[dict]:
        if path not in self._rows:
            with open(path, newline="", encoding="utf-8") as fh:
                self._rows[path] = list(csv.DictReader(fh))
        return self._rows[path]

    def per_task(self, contest: Contest, method: str) -> dict[tuple, float] | None:
        """Task → the share of its episodes (repeats) that succeed, for ``method`` in the contest's cell; None
        when no CSV of its sources names the tasks."""
        for source in contest.results.sources:
            if method not in source.methods or source.csv is None:
                continue
            rows = [r for r in self.rows(source.csv) if r.get("method") == method]
            if not rows or "task" not in rows[0]:
                return None
            budget = source.summary.budget
            outcomes: dict[tuple, list[bool]] = {}
            for r in rows:
                if all(r.get(k) == v for k, v in contest.where.items()) and all(
                    float(r[k]) < v for k, v in contest.below.items()
                ):
                    key = tuple(r.get(c) for c in TASK_COLUMNS)
                    outcomes.setdefault(key, []).append(succeeded(r, contest.results.protocol, budget))
            return {k: sum(v) / len(v) for k, v in outcomes.items()}
        return None


def succeeded(row: dict, protocol: str, budget: int) -> bool:
    """Whether an episodes.csv row counts as a success in ``protocol`` (exploration: the target came into
    view within ``budget`` actions; otherwise its ``success`` column)."""
    if protocol == "exploration":
        return 0 <= int(row["first_in_view"]) <= budget
    return row["success"] == "True"


def compare(contest: Contest, data: EpisodeData) -> list[Difference]:
    """Each agent of the contest against each baseline: the best one first (the first in the paper's order when
    tied), then the others in the paper's order."""
    baselines = {m: r for m, r in contest.rates.items() if not parse_method(m).is_agent}
    if not baselines:
        return []
    best = max(baselines, key=lambda m: baselines[m][0])  # dicts keep the paper's order: ties go to the first
    names = list(contest.rates)
    out = []
    for agent, (rate, ci) in contest.rates.items():
        if not parse_method(agent).is_agent:
            continue
        mine = data.per_task(contest, agent)
        for baseline in [best, *(m for m in baselines if m != best)]:
            base_rate, base_ci = baselines[baseline]
            theirs = data.per_task(contest, baseline)
            if mine and theirs and mine.keys() == theirs.keys():
                tasks = sorted(mine)
                interval = paired_bootstrap(np.array([mine[t] for t in tasks]), np.array([theirs[t] for t in tasks]))
                method = PAIRED.format(n=len(tasks))
            else:
                interval, method = newcombe_interval(rate, ci, base_rate, base_ci), UNPAIRED
            out.append(Difference(contest.label, method_label(agent, names), method_label(baseline, names), rate,
                                  base_rate, interval, method, best=baseline == best))  # fmt: skip
    return out


def describe(d: Difference) -> str:
    """One cell's line: ``New apartment · Ground truth: Ours .193 vs Random + threshold .287, −.094 (95%
    interval −.150 to −.038, paired bootstrap over 500 tasks): worse``."""
    if d.interval is None:
        spread = f"no interval: too few tasks ({d.method})"
    else:
        spread = f"95% interval {fmt_signed(d.interval[0])} to {fmt_signed(d.interval[1])}, {d.method}"
    return (f"{d.label}: {d.ours} {fmt_rate(d.ours_rate)} vs {d.baseline} {fmt_rate(d.baseline_rate)}, "
            f"{fmt_signed(d.difference)} ({spread}): {d.outcome}.")  # fmt: skip


def table_verdict(table: Table, data: EpisodeData) -> tuple[str, str, list[str]] | None:
    """The verdict of one table: its name, a summary sentence and one line per cell and baseline; None when it
    compares no agent with a baseline."""
    differences = [d for c in table.contests for d in compare(c, data)]
    if not differences:
        return None
    against_best = [d for d in differences if d.best]
    counts = {o: sum(d.outcome == o for d in against_best) for o in ("better", "worse", "no clear difference")}
    cells = f"{len(against_best)} cell" + ("s" if len(against_best) != 1 else "")
    every = sum(all(e.outcome == "better" for e in differences if e.label == d.label and e.ours == d.ours)
                for d in against_best)  # fmt: skip
    summary = (f"of {cells} (success rates), the agent is better than the best baseline in {counts['better']}, "
               f"worse in {counts['worse']}, not clearly different in {counts['no clear difference']}; better "
               f"than every baseline in {every}.")  # fmt: skip
    return table.name or table.title, summary, [describe(d) for d in differences]


def verdicts(tables: Sequence[Table], data: EpisodeData | None = None) -> list[tuple[str, str, list[str]]]:
    """The verdict of every table that compares the agent with a baseline, in the tables' order (``data``: the
    report's CSV reader, shared so that each file is read once)."""
    data = data or EpisodeData()
    return [v for t in tables if (v := table_verdict(t, data)) is not None]
