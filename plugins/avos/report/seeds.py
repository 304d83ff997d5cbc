"""The agent over all its seeds: for every cell of the tables, the kept seed's success (the paper's "ours"), each
seed's, and the mean over seeds with a 95% bootstrap interval over seeds and tasks (what a user gets on average).

A seed's agent is evaluated as the method ``ours:RUN/seed_K`` beside the run's kept agent ``ours:RUN``, on the
same tasks; the tables show the kept agent, this table the seeds.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from avos.policy import parse_method
from avos.report.tables import Cell, Table, fmt_rate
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


def seeds_table(tables: Sequence[Table], data: EpisodeData | None = None) -> Table | None:
    """One row per table cell and agent run whose seeds were evaluated beside it; None when none were."""
    data = data or EpisodeData()
    found = []  # (table name, contest, agent, {seed: method})
    for table in tables:
        for contest in table.contests:
            for agent in contest.rates:
                seeds = _seed_methods(agent, contest.results.methods)
                if seeds:
                    found.append((table.name, contest, agent, seeds))
    if not found:
        return None
    numbers = sorted({k for *_, seeds in found for k in seeds})
    rows = []
    for name, contest, agent, seeds in found:
        per_task = {k: data.per_task(contest, m) for k, m in seeds.items()}
        keys = sorted(next(iter(per_task.values())) or {})
        if not keys or any(p is None or sorted(p) != keys for p in per_task.values()):
            continue  # the seeds did not all run the same tasks: no mean to give
        success = np.array([[per_task[k][t] for t in keys] for k in seeds])
        interval = seeds_bootstrap(success)
        mean = f"{fmt_rate(float(success.mean()))}"
        if interval is not None:
            mean += f" ({fmt_rate(interval[0])}–{fmt_rate(interval[1])})"
        by_seed = {k: fmt_rate(float(row.mean())) for k, row in zip(seeds, success, strict=True)}
        rows.append([Cell(f"{name} · {contest.label}"), Cell(fmt_rate(contest.rates[agent][0])),
                     *(Cell(by_seed.get(k, "–")) for k in numbers), Cell(mean)])  # fmt: skip
    if not rows:
        return None
    sources = []
    for _, contest, _, _ in found:
        sources += [o for o in contest.results.sources if o not in sources]
    return Table(
        key="seeds",
        title='The agent over its seeds: the kept seed (the tables\' "Ours"), every seed, and the mean over seeds '
        "with its 95% bootstrap interval over seeds and tasks.",
        columns=["Cell", "Ours (kept seed)", *(f"seed {k}" for k in numbers), "Mean over seeds (95% interval)"],
        rows=rows,
        sources=sources,
        name="Seeds",
    )
