"""The report's opening lines: for each table, the agent against every baseline in each of its cells.

A cell is one column of success rates the table compares (a :class:`~avos.report.tables.Contest`). The verdict
gives the difference "ours − baseline" with a 95% interval and the probability of improvement, for the best
baseline of the cell first and then for each other one, paired on the tasks both methods ran: a percentile
bootstrap over tasks for the kept agent and, where the agent's seeds were evaluated too, a Student-t over seeds ×
the same tasks for its mean over seeds (:mod:`avos.report.intervals`). Two methods of a cell that did not run the
same tasks (or whose episodes.csv is missing) are an error, unless unpaired comparisons are asked for
(``avos report --unpaired``): then Newcombe's interval for two independent rates, and the line says so. The agent
is better (or worse) in a cell when the whole interval lies above (below) zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avos import AvosError
from avos.evaluation.names import method_label
from avos.policy import parse_method
from avos.report.intervals import (
    newcombe_interval,
    paired_bootstrap,
    paired_seeds_interval,
    probability_of_improvement,
)
from avos.report.seeds import seed_scores
from avos.report.tables import Contest, Table, fmt_rate
from avos.report.tasks import source_of, task_outcomes

PAIRED = "paired bootstrap over {n} tasks"
SEEDS = "Student-t over {k} seeds × the same {n} tasks"
UNPAIRED = "unpaired, as asked with --unpaired: Newcombe's interval from the two rates' Wilson intervals"
OUTCOMES = ("better", "worse", "no clear difference")


@dataclass(frozen=True)
class Difference:
    """``ours − baseline`` in one cell: the rates, the difference, its 95% interval (None: too few tasks or
    seeds), how it was computed, whether the baseline is the cell's best, the probability of improvement (None
    when unpaired) and the agent's number of seeds (0: the kept agent alone)."""

    label: str
    ours: str
    baseline: str
    ours_rate: float
    baseline_rate: float
    interval: tuple[float, float] | None
    method: str
    best: bool = True
    improvement: float | None = None
    seeds: int = 0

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


def paired_outcomes(contest: Contest, agent: str, baseline: str, unpaired: bool = False) -> tuple[dict, dict] | None:
    """The two methods' per-task successes (:func:`~avos.report.tasks.task_outcomes`) over the same tasks; None
    when they cannot be paired and ``unpaired`` allows it.

    Raises
    ------
    AvosError
        Naming the folders, when the two cannot be paired (other tasks, or no episodes.csv naming them) and
        ``unpaired`` is false.
    """
    mine, theirs = task_outcomes(contest, agent), task_outcomes(contest, baseline)
    if mine is not None and theirs is not None and mine.keys() == theirs.keys():
        return mine, theirs
    if unpaired:
        return None
    a, b = source_of(contest, agent), source_of(contest, baseline)
    missing = [(o, m) for o, m, found in ((a, agent, mine), (b, baseline, theirs)) if found is None]
    if missing:
        (o, m), *_ = missing
        why = f"{o.folder}: no episodes.csv naming the tasks of {m}, to pair it with the other method"
    else:
        why = f"{a.folder} and {b.folder}: {agent} and {baseline} ran different tasks"
    raise AvosError(f"{why} in {contest.label}; evaluate both on one task list, or pass --unpaired for Newcombe's "
                    "unpaired interval.")  # fmt: skip


def _runs(outcomes: dict, tasks: list) -> np.ndarray | None:
    """Float [repeats, tasks] of a method's successes (None when the tasks have different numbers of repeats)."""
    if len({len(outcomes[t]) for t in tasks}) != 1:
        return None
    return np.array([outcomes[t] for t in tasks], dtype=float).T


def _against(contest: Contest, agent: str, baseline: str, unpaired: bool, names: list, best: bool) -> list[Difference]:
    """The kept agent against one baseline and, where its seeds ran the same tasks, its mean over seeds."""
    (rate, ci), (base_rate, base_ci) = contest.rates[agent], contest.rates[baseline]
    labels = method_label(agent, names), method_label(baseline, names)
    pair = paired_outcomes(contest, agent, baseline, unpaired)
    if pair is None:
        interval = newcombe_interval(rate, ci, base_rate, base_ci)
        return [Difference(contest.label, *labels, rate, base_rate, interval, UNPAIRED, best)]
    mine, theirs = pair
    tasks = sorted(mine)
    ours_runs, theirs_runs = (_runs(o, tasks) if tasks else None for o in (mine, theirs))
    x, y = (np.array([np.mean(o[t]) for t in tasks]) for o in (mine, theirs))
    paired_runs = ours_runs is not None and theirs_runs is not None
    improvement = probability_of_improvement(ours_runs, theirs_runs) if paired_runs else None
    out = [Difference(contest.label, *labels, rate, base_rate, paired_bootstrap(x, y), PAIRED.format(n=len(tasks)),
                      best, improvement)]  # fmt: skip
    found = seed_scores(contest, agent)
    if found is not None and found[1] == tasks and theirs_runs is not None:
        seeds, _, success = found
        out.append(Difference(
            contest.label, f"{labels[0]} over {len(seeds)} seeds", labels[1], float(success.mean()), float(y.mean()),
            paired_seeds_interval(success, y), SEEDS.format(k=len(seeds), n=len(tasks)), best,
            probability_of_improvement(success, theirs_runs), len(seeds),
        ))  # fmt: skip
    return out


def compare(contest: Contest, unpaired: bool = False) -> list[Difference]:
    """Each agent of the contest against each baseline: the best one first (the first in the paper's order when
    tied), then the others in the paper's order; unpaired comparisons only when ``unpaired``
    (:func:`paired_outcomes`)."""
    baselines = [m for m in contest.rates if not parse_method(m).is_agent]
    if not baselines:
        return []
    best = max(baselines, key=lambda m: contest.rates[m][0])  # dicts keep the paper's order: ties go to the first
    names = list(contest.rates)
    return [
        d
        for agent in contest.rates
        if parse_method(agent).is_agent
        for baseline in [best, *(m for m in baselines if m != best)]
        for d in _against(contest, agent, baseline, unpaired, names, baseline == best)
    ]


def describe(d: Difference) -> str:
    """One cell's line: ``New apartment · Ground truth: Ours .193 vs Random + threshold .287, −.094 (95%
    interval −.150 to −.038, paired bootstrap over 500 tasks): worse; probability of improvement .453.``"""
    if d.interval is None:
        spread = f"no interval: too few tasks or seeds ({d.method})"
    else:
        spread = f"95% interval {fmt_signed(d.interval[0])} to {fmt_signed(d.interval[1])}, {d.method}"
    improvement = "" if d.improvement is None else f"; probability of improvement {fmt_rate(d.improvement)}"
    return (f"{d.label}: {d.ours} {fmt_rate(d.ours_rate)} vs {d.baseline} {fmt_rate(d.baseline_rate)}, "
            f"{fmt_signed(d.difference)} ({spread}): {d.outcome}{improvement}.")  # fmt: skip


def _counts(differences: Sequence[Difference]) -> str:
    """How the agent fares against the best baseline of each cell, and in how many cells it beats every one."""
    against_best = [d for d in differences if d.best]
    counts = {o: sum(d.outcome == o for d in against_best) for o in OUTCOMES}
    every = sum(all(e.outcome == "better" for e in differences if e.label == d.label and e.ours == d.ours)
                for d in against_best)  # fmt: skip
    return (f"better than the best baseline in {counts['better']}, worse in {counts['worse']}, not clearly "
            f"different in {counts['no clear difference']}; better than every baseline in {every}")  # fmt: skip


def table_verdict(table: Table, unpaired: bool = False) -> tuple[str, str, list[str]] | None:
    """The verdict of one table: its name, a summary sentence and one line per cell and baseline; None when it
    compares no agent with a baseline."""
    differences = [d for c in table.contests for d in compare(c, unpaired)]
    if not differences:
        return None
    kept = [d for d in differences if not d.seeds]
    cells = sum(d.best for d in kept)
    summary = f"of {cells} cell{'s' if cells != 1 else ''} (success rates), the agent is {_counts(kept)}."
    over_seeds = [d for d in differences if d.seeds]
    if over_seeds:
        summary += f" Its mean over seeds is {_counts(over_seeds)}."
    return table.name or table.title, summary, [describe(d) for d in differences]


def verdicts(tables: Sequence[Table], unpaired: bool = False) -> list[tuple[str, str, list[str]]]:
    """The verdict of every table that compares the agent with a baseline, in the tables' order (``unpaired``:
    allow Newcombe's unpaired interval where two methods cannot be paired, instead of an error)."""
    return [v for t in tables if (v := table_verdict(t, unpaired)) is not None]
