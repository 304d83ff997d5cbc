"""The agent over all its seeds: for every cell of the tables, the kept seed's success (the paper's "ours"), each
seed's, and the mean over seeds with its 95% interval, seeds and tasks both treated as samples
(:func:`~avos.report.intervals.seeds_interval`: Student-t over seeds; what a user gets on average).

A seed's agent is evaluated as the method ``ours:RUN/seed_K``, on the same tasks as the run's other seeds and,
usually, its kept agent ``ours:RUN``; the tables show the kept agent, this table the seeds (of every run with
seeds, its kept agent evaluated or not).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avos.evaluation.names import method_label
from avos.policy import agent_id, parse_method
from avos.report.intervals import seeds_interval
from avos.report.tables import Cell, Contest, Table, fmt_rate
from avos.report.tasks import per_task


def seed_methods(agent: str, methods) -> dict[int, str]:
    """Seed number → method id of each ``ours:RUN/seed_K`` in ``methods`` that belongs to ``agent``'s run."""
    run = parse_method(agent)
    specs = [parse_method(m) for m in methods]
    return dict(sorted((s.seed, s.id) for s in specs if s.seed is not None and s.same_run(run)))


def seed_scores(contest: Contest, agent: str) -> tuple[list[int], list[tuple], np.ndarray] | None:
    """The seeds of ``agent``'s run evaluated in the contest's cell: their numbers, the tasks (as the CSVs name
    them) and each seed's success on each task (float [seeds, tasks]); None without seeds, or when they did not
    all run the same tasks."""
    seeds = seed_methods(agent, contest.results.methods)
    if not seeds:
        return None
    found = {k: per_task(contest, m) for k, m in seeds.items()}
    keys = sorted(next(iter(found.values())) or {})
    if not keys or any(p is None or sorted(p) != keys for p in found.values()):
        return None
    return list(seeds), keys, np.array([[found[k][t] for t in keys] for k in seeds])


@dataclass(frozen=True)
class SeedCell:
    """One cell of a table for one agent run over its seeds: the ``table``'s short name ("Table I"), the
    ``contest`` (the cell) it belongs to, the kept ``agent``'s method id, each seed's success, their mean over seeds and
    tasks and its 95% interval (:func:`~avos.report.intervals.seeds_interval`; None with one seed or task)."""

    table: str
    contest: Contest
    agent: str
    by_seed: dict[int, float]
    mean: float
    interval: tuple[float, float] | None

    @property
    def kept(self) -> float | None:
        """The kept agent's success in the cell (None when only the seeds were evaluated)."""
        found = self.contest.rates.get(self.agent)
        return None if found is None else found[0]

    @property
    def name(self) -> str:
        """The cell as the seeds table names it: "Table I · New apartment · Ground truth"."""
        return f"{self.table} · {self.contest.label}"

    def mean_text(self) -> str:
        """The mean with its interval: ``.476 (.441–.514)``."""
        text = fmt_rate(self.mean)
        return text if self.interval is None else f"{text} ({fmt_rate(self.interval[0])}–{fmt_rate(self.interval[1])})"


def seeded_runs(contest: Contest) -> list[str]:
    """The kept agent's method id (``ours:RUN``) of every run with seeds evaluated in the contest's cell: the runs
    the table shows first, in its order, then those of which only the seeds were evaluated."""
    seeded = dict.fromkeys(s.run for s in map(parse_method, contest.results.methods) if s.seed is not None)
    shown = {parse_method(m).run: m for m in contest.rates if parse_method(m).is_agent}
    return [m for run, m in shown.items() if run in seeded] + [agent_id(r) for r in seeded if r not in shown]


def seed_cells(tables: Sequence[Table]) -> list[SeedCell]:
    """Every (table cell, agent run) whose seeds were evaluated on the same tasks."""
    cells = []
    for table in tables:
        for contest in table.contests:
            for agent in seeded_runs(contest):
                found = seed_scores(contest, agent)
                if found is None:
                    continue
                seeds, _, success = found
                by_seed = {k: float(row.mean()) for k, row in zip(seeds, success, strict=True)}
                cells.append(SeedCell(table.name, contest, agent, by_seed,
                                      float(success.mean()), seeds_interval(success)))  # fmt: skip
    return cells


def cell_sources(cells: Sequence[SeedCell]) -> list:
    """The evaluations behind ``cells``, each once, in order of first use."""
    sources = []
    for c in cells:
        sources += [o for o in c.contest.results.sources if o not in sources]
    return sources


def seeds_table(cells: Sequence[SeedCell]) -> Table | None:
    """One row per :class:`SeedCell` (table cell and agent run, the run named when there are several); None when
    there are none."""
    if not cells:
        return None
    numbers = sorted({k for c in cells for k in c.by_seed})
    agents = list(dict.fromkeys(c.agent for c in cells))
    named = len(agents) > 1  # several runs: a column names each row's
    rows = [[Cell(c.name), *([Cell(method_label(c.agent, agents))] if named else []),
             Cell(fmt_rate(c.kept)),
             *(Cell(fmt_rate(c.by_seed[k]) if k in c.by_seed else "–") for k in numbers), Cell(c.mean_text())]
            for c in cells]  # fmt: skip
    lead = ["Cell", "Agent"] if named else ["Cell"]
    return Table(
        key="seeds",
        title='The agent over its seeds: the kept seed (the tables\' "Ours"), every seed, and the mean over seeds '
        "with its 95% interval (Student-t over seeds, seeds and tasks both treated as samples).",
        columns=[*lead, "Ours (kept seed)", *(f"seed {k}" for k in numbers), "Mean over seeds (95% interval)"],
        lead=len(lead),
        rows=rows,
        sources=cell_sources(cells),
        name="Seeds",
    )
