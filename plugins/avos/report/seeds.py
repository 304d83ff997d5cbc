"""The agent over all its seeds: for every cell of the tables, the kept seed's success (the paper's "ours"), each
seed's, and the mean over seeds with a 95% bootstrap interval over seeds and tasks (what a user gets on average).

A seed's agent is evaluated as the method ``ours:RUN/seed_K`` beside the run's kept agent ``ours:RUN``, on the
same tasks; the tables show the kept agent, this table the seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avos.evaluation.names import method_label
from avos.policy import parse_method
from avos.report.tables import Cell, Contest, Table, fmt_rate
from avos.report.verdict import BOOTSTRAP_DRAWS, EpisodeData


def seeds_bootstrap(success: np.ndarray, seed: int = 0) -> tuple[float, float] | None:
    """The 95% percentile interval of the mean over seeds and tasks, resampling both (the tasks paired across seeds).

    Parameters
    ----------
    success
        Float [K seeds, n tasks]: each seed's success on each task (averaged over repeats).
    seed
        Fixes the resampling.

    Returns
    -------
    tuple of float or None
        (low, high), or None with fewer than two tasks.
    """
    k, n = success.shape
    if n < 2:
        return None
    rng = np.random.default_rng(seed)
    # a draw's mean is c · S · w / (k n) with c, w how often each seed and each task is drawn
    seeds = rng.multinomial(k, np.full(k, 1 / k), size=BOOTSTRAP_DRAWS)
    tasks = rng.multinomial(n, np.full(n, 1 / n), size=BOOTSTRAP_DRAWS)
    means = np.einsum("bk,kn,bn->b", seeds, success, tasks) / (k * n)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def _seed_methods(agent: str, methods) -> dict[int, str]:
    """Seed number → method id of each ``ours:RUN/seed_K`` in ``methods`` that belongs to ``agent``'s run."""
    run = parse_method(agent)
    specs = [parse_method(m) for m in methods]
    return dict(sorted((s.seed, s.id) for s in specs if s.seed is not None and s.same_run(run)))


@dataclass(frozen=True)
class SeedCell:
    """One cell of a table for one agent run over its seeds: the ``table``'s short name ("Table I"), the
    ``contest`` (the cell) it belongs to, the kept ``agent``'s method id, each seed's success, their mean over seeds and
    tasks and its 95% bootstrap interval (None with fewer than two tasks)."""

    table: str
    contest: Contest
    agent: str
    by_seed: dict[int, float]
    mean: float
    interval: tuple[float, float] | None

    @property
    def name(self) -> str:
        """The cell as the seeds table names it: "Table I · New apartment · Ground truth"."""
        return f"{self.table} · {self.contest.label}"

    def mean_text(self) -> str:
        """The mean with its interval: ``.476 (.441–.514)``."""
        text = fmt_rate(self.mean)
        return text if self.interval is None else f"{text} ({fmt_rate(self.interval[0])}–{fmt_rate(self.interval[1])})"


def seed_cells(tables: Sequence[Table], data: EpisodeData | None = None) -> list[SeedCell]:
    """Every (table cell, agent run) whose seeds were evaluated beside the run's kept agent on the same tasks."""
    data = data or EpisodeData()
    cells = []
    for table in tables:
        for contest in table.contests:
            for agent in contest.rates:
                seeds = _seed_methods(agent, contest.results.methods)
                if not seeds:
                    continue
                per_task = {k: data.per_task(contest, m) for k, m in seeds.items()}
                keys = sorted(next(iter(per_task.values())) or {})
                if not keys or any(p is None or sorted(p) != keys for p in per_task.values()):
                    continue  # the seeds did not all run the same tasks: no mean to give
                success = np.array([[per_task[k][t] for t in keys] for k in seeds])
                by_seed = {k: float(row.mean()) for k, row in zip(seeds, success, strict=True)}
                cells.append(SeedCell(table.name, contest, agent, by_seed,
                                      float(success.mean()), seeds_bootstrap(success)))  # fmt: skip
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
             Cell(fmt_rate(c.contest.rates[c.agent][0])),
             *(Cell(fmt_rate(c.by_seed[k]) if k in c.by_seed else "–") for k in numbers), Cell(c.mean_text())]
            for c in cells]  # fmt: skip
    lead = ["Cell", "Agent"] if named else ["Cell"]
    return Table(
        key="seeds",
        title='The agent over its seeds: the kept seed (the tables\' "Ours"), every seed, and the mean over seeds '
        "with its 95% bootstrap interval over seeds and tasks.",
        columns=[*lead, "Ours (kept seed)", *(f"seed {k}" for k in numbers), "Mean over seeds (95% interval)"],
        lead=len(lead),
        rows=rows,
        sources=cell_sources(cells),
        name="Seeds",
    )
